"""What the device makes of the force the filter asks for: saturation at its f_max and the
time-domain passivity observer and controller on the handle port (docs/haptics.md, "Passivity"
and "Devices").

The port is the handle's: the force f the device puts on the handle (N) and the handle's
velocity q_dot (m/s), measured as the change of the operator's command over a step divided by
the handle gain g (v_ref = g q, so q_dot = (v_ref_k - v_ref_{k-1}) / (g h)). The power into
the handle is f q_dot; the rest of the loop (network, filter, robot) is a one-port that must
not give out more energy than it took:

    E_k = E_{k-1} - f_k q_dot_k h >= 0                      (J, the observed energy)

with the force f_k the device renders from step k on paired with the newest velocity
measured when it is chosen (Hannaford & Ryu 2002's sample pairing). Where the requested force
would make E_k negative the controller renders instead the force that brings E_k to 0: it
only ever lowers a force that pushes the handle along its motion, never raises one, so it
stays within f_max and it never touches v_new or omega (the filter's contract is unaffected).
"""
from __future__ import annotations

import math

import numpy as np

from ..scenario.haptic import HapticConfig
from ..units import COLUMN, Bus

#: Per-robot columns a run gains when any robot has a [haptic] layer or a saturating device,
#: with their units (signals.csv: ``<robot>.<column>``; docs/haptics.md).
COLUMNS: tuple[tuple[str, str], ...] = (
    ("force_requested", "N"),
    ("force_felt", "N"),
    ("haptic_energy", "J"),
    ("haptic_dissipated", "J"),
)
#: The handle travel (m) assumed where neither the device nor the operator model gives one:
#: the human model's q_max (docs/operators.md).
DEFAULT_WORKSPACE = 0.05


def config_of(robot) -> HapticConfig:
    """A robot's haptic settings (the plain ones where it has none, also for a scenario read
    without the loader)."""
    config = getattr(robot, "haptic", None)
    return config if isinstance(config, HapticConfig) else HapticConfig()


def configs(scenario) -> list[HapticConfig]:
    """Each robot's haptic settings (:func:`config_of`)."""
    return [config_of(r) for r in scenario.robots]


def extra_columns(scenario) -> tuple[str, ...]:
    """The bus columns the scenario's haptic layer adds after SIGNALS: :data:`COLUMNS` when any
    robot's force is not the paper's, else none (the run is then the paper's, bit for bit)."""
    return tuple(name for name, _ in COLUMNS) if any(not c.plain for c in configs(scenario)) else ()


def handle_gain(robot, device) -> float:
    """g (m/s per m of handle travel) of ``robot``'s operator: a source's own ``params.g`` (the
    human model's v_ref = g q), else v_max / workspace, the device's workspace or
    :data:`DEFAULT_WORKSPACE`."""
    g = getattr(getattr(robot.source, "params", None), "g", None)
    if isinstance(g, (int, float)) and math.isfinite(g) and g > 0:
        return float(g)
    workspace = device.workspace if device.workspace is not None else DEFAULT_WORKSPACE
    v_max = robot.v_max if robot.v_max > 0 else 0.5
    return v_max / workspace


class HandleLayer:
    """Saturation and the passivity layer of every robot's device, on one bus's force column.

    ``master`` is the run's bus, into whose extra columns (:data:`COLUMNS`) each step's
    requested and felt force (N), observed energy and energy dissipated so far (J) go, whatever
    bus the layer renders on.
    """

    def __init__(self, scenario, master: Bus, local: tuple[int, ...] = ()):
        cfgs = configs(scenario)
        n = len(cfgs)
        # the robots whose device renders locally (orchestrator.haptics.local) are left alone
        self._rows = [i for i in range(n) if i not in local]
        self._mine = slice(None) if len(self._rows) == n else self._rows  # the rows it writes
        self.f_max = np.array([c.device.f_max for c in cfgs])
        self.tdpa = np.array([c.passivity == "tdpa" for c in cfgs])
        self.gain = np.array([handle_gain(r, c.device) for r, c in zip(scenario.robots, cfgs)])
        self.acts = np.array([not c.plain and i in self._rows for i, c in enumerate(cfgs)])
        self.tdpa &= self.acts
        self._master = master
        self._cols = [master.columns[name] for name, _ in COLUMNS]
        self.energy = np.zeros(n)
        self.dissipated = np.zeros(n)
        self._last = np.zeros(n)
        self._h = 0.0

    def start(self, h: float) -> None:
        """Start a run at step ``h`` (s): no energy stored, the handle at rest."""
        self._h = float(h)
        self.energy[:] = 0.0
        self.dissipated[:] = 0.0
        self._last[:] = 0.0

    def render(self, force: np.ndarray, v_ref: np.ndarray) -> None:
        """Turn the requested ``force`` (N, a bus column, changed in place) into the force the
        devices render, given the operators' newest commands ``v_ref`` (m/s)."""
        requested = force.copy()
        speed = (v_ref - self._last) / (self.gain * self._h)  # m/s of the handle over the last step
        self._last[:] = v_ref
        felt = np.clip(requested, -self.f_max, self.f_max)
        t = self.tdpa
        if t.any():
            work = felt * speed * self._h  # J the device would put into the handle
            over = t & (work > self.energy)
            if over.any():
                # the force whose work is exactly the energy stored: same sign, smaller; none where
                # the handle's motion over the step underflows to 0 (0/0 would render NaN)
                motion = speed[over] * self._h
                felt[over] = np.divide(self.energy[over], motion, out=np.zeros_like(motion), where=motion != 0.0)
                self.dissipated[over] += work[over] - self.energy[over]
                work[over] = self.energy[over]
            self.energy[t] -= work[t]  # exactly >= 0: work <= energy wherever it acts
        force[:] = np.where(self.acts, felt, requested)  # a plain robot's force untouched, -0.0 kept
        d, r = self._master.data, self._mine
        for col, values in zip(self._cols, (requested, force, self.energy, self.dissipated)):
            d[r, col] = values[r]
