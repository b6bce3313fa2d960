"""The human-operator model on a 1-DOF haptic handle, with its unblocking law
(docs/operators.md source 3)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from orchestrator.errors import SourceError

from .base import _check_step, _is_real, _nonnegative, _param, _positive, _real

#: Largest sub-step (s) of the handle integration when the workspace stop is near.
HANDLE_SUBSTEP = 1e-3


def _patience(value: object) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0 and not math.isnan(value)
    return None if ok else "must be a number >= 0, or inf to switch unblocking off"


def _unblock_max(value: object) -> str | None:
    ok = _is_real(value) and 0 < value <= math.pi
    return None if ok else "must be a number in (0, π]"


def _seed(value: object) -> str | None:
    ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
    return None if ok else "must be an integer >= 0"


def _is_point(value: object) -> bool:
    return (isinstance(value, (list, tuple)) and len(value) == 2 and all(_is_real(c) for c in value))


def _point(value: object) -> str | None:
    return None if _is_point(value) else "must be a point [x, y] of two finite numbers (m)"


def _points(value: object) -> str | None:
    ok = isinstance(value, (list, tuple)) and all(_is_point(p) for p in value)
    return None if ok else "must be a list of points [[x, y], ...] of finite numbers (m)"


@dataclass(frozen=True)
class HumanParameters:
    """Parameters of the human-operator model; each is a scenario key.

    Attributes
    ----------
    goal : (float, float)
        Final target (m). Scenario default: the robot's goal.
    waypoints : tuple of (float, float)
        Targets (m) visited in order before the goal.
    waypoint_tolerance : float
        Distance (m) at which the operator switches to the next target.
    goal_tolerance : float
        Distance (m) to the goal at which the task is done: from then on the
        intended speed v* and the intended turn rate are 0.
    slow_radius : float
        Distance (m) to the goal below which v* shrinks linearly to 0. The
        default 1 m asks a robot at 0.5 m/s for 0.25 m/s² of deceleration,
        inside what the paper's plant can do (0.37 m/s²), so it stops on the
        goal instead of overshooting it.
    k_theta : float
        Heading gain K_θ (1/s): ω_ref = clamp(K_θ·wrap(θ_des − θ), ±ω_max).
    omega_max : float
        Largest |ω_ref| (rad/s).
    veer_max : float
        Right-veer habit (rad): θ_des = bearing − veer_max·min(1, |f|/f_sat).
        Positive veers right (clockwise); 0 switches the habit off.
    f_sat : float
        Force magnitude (N) at which the veer reaches veer_max.
    g : float
        Handle gain (m/s)/m: v_ref = g·q, q* = v*/g.
    q_max : float
        Handle workspace (m): |q| <= q_max; the handle stops at the limit.
    m_d : float
        Handle mass (kg).
    k_h : float
        Arm stiffness (N/m) holding the handle at q*.
    b_h : float
        Arm damping (N·s/m).
    b_d : float
        Device damping (N·s/m).
    reaction_delay : float
        Delay (s) on what the operator perceives: the robot pose used for the
        intent and the force that triggers the veer. Rounded to whole steps.
    noise_v : float
        Standard deviation (m/s) of the noise added to v_ref.
    noise_omega : float
        Standard deviation (rad/s) of the noise added to ω_ref.
    noise_tau : float
        Correlation time (s) of the noise (Ornstein–Uhlenbeck); 0 makes the
        samples independent.
    noise_step : float
        Time (s) between noise samples; the noise is held in between. The
        samples sit on a fixed time grid, so the same seed gives the same noise
        at any communication step h.
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``).
    unblock_force : float
        Unblocking threshold (N): a perceived |f| above it counts as blocked.
    patience : float
        Unblocking patience (s): once blocked for longer than this, the
        operator turns further from the target, up to ``unblock_max``, to drive
        round what blocks the robot. ``inf`` switches unblocking off.
    unblock_max : float
        Largest unblocking turn (rad) from the target direction, first on the
        veer side (right for veer_max >= 0, left otherwise); after another
        ``patience`` blocked there, on the other side.
    unblock_rate : float
        Rate (rad/s) at which the unblocking turn grows, and shrinks once free.
    unblock_release : float
        Time (s) the perceived |f| must stay at most ``unblock_force`` before
        the turn shrinks and the blocked time starts again from 0.
    """

    goal: tuple[float, float] = _param(dataclasses.MISSING, "m", "goal [x, y]; default: the robot's goal "
                                       "from the scenario", _point)
    waypoints: tuple[tuple[float, float], ...] = _param((), "m", "points [[x, y], ...] visited in order "
                                                        "before the goal", _points)
    waypoint_tolerance: float = _param(0.3, "m", "distance at which the operator switches to the next "
                                       "waypoint", _positive)
    goal_tolerance: float = _param(0.05, "m", "distance to the goal at which the task is done "
                                   "(v* = 0, no turning)", _nonnegative)
    slow_radius: float = _param(1.0, "m", "distance to the goal below which v* shrinks linearly to 0",
                                _positive)
    k_theta: float = _param(1.5, "1/s", "heading gain K_θ: ω_ref = clamp(K_θ·wrap(θ_des − θ), ±ω_max)",
                            _nonnegative)
    omega_max: float = _param(1.0, "rad/s", "largest magnitude of ω_ref", _positive)
    veer_max: float = _param(0.8, "rad", "right-veer habit: θ_des = bearing − veer_max·min(1, abs(f)/f_sat) "
                             "(positive = right, 0 = off)", _real)
    f_sat: float = _param(5.0, "N", "force magnitude at which the veer reaches veer_max", _positive)
    g: float = _param(10.0, "(m/s)/m", "handle gain: v_ref = g·q", _positive)
    q_max: float = _param(0.05, "m", "handle workspace: −q_max <= q <= q_max", _positive)
    m_d: float = _param(0.2, "kg", "handle mass", _positive)
    k_h: float = _param(200.0, "N/m", "arm stiffness holding the handle at q* = v*/g (0 with b_h = 0: "
                        "hands off)", _nonnegative)
    b_h: float = _param(10.0, "N·s/m", "arm damping", _nonnegative)
    b_d: float = _param(1.0, "N·s/m", "device damping", _nonnegative)
    reaction_delay: float = _param(0.2, "s", "delay on what the operator perceives (pose and force), "
                                   "rounded to whole steps", _nonnegative)
    noise_v: float = _param(0.01, "m/s", "standard deviation of the noise on v_ref", _nonnegative)
    noise_omega: float = _param(0.02, "rad/s", "standard deviation of the noise on ω_ref", _nonnegative)
    noise_tau: float = _param(0.1, "s", "correlation time of the noise (0 = independent samples)",
                              _nonnegative)
    noise_step: float = _param(0.01, "s", "time between noise samples, held in between; the same seed "
                               "gives the same noise at any h", _positive)
    seed: int = _param(0, "", "seed of the noise generator; give each robot its own", _seed)
    unblock_force: float = _param(3.0, "N", "unblocking: a perceived force magnitude above this counts as "
                                  "blocked", _nonnegative)
    patience: float = _param(2.0, "s", "unblocking: time blocked before the operator turns further; "
                             "inf switches unblocking off", _patience)
    unblock_max: float = _param(math.pi / 2, "rad", "unblocking: largest turn from the target direction, "
                                "first on the veer side (right for veer_max >= 0), then the other", _unblock_max)
    unblock_rate: float = _param(0.5, "rad/s", "unblocking: rate at which the turn grows, and shrinks "
                                 "again once free", _positive)
    unblock_release: float = _param(2.0, "s", "unblocking: time below unblock_force after which the turn "
                                    "shrinks and the patience starts again", _nonnegative)

    def __post_init__(self):
        messages = [f"{name} = {value!r} {message}" for name, value, message in self.problems()]
        if messages:
            raise ValueError("invalid human-operator parameters: " + "; ".join(messages))
        # TOML gives 200 for 200.0: store floats so equal parameters compare equal
        for f in dataclasses.fields(self):
            if f.type in ("float", float):
                object.__setattr__(self, f.name, float(getattr(self, f.name)))
        object.__setattr__(self, "goal", (float(self.goal[0]), float(self.goal[1])))
        object.__setattr__(self, "waypoints", tuple((float(p[0]), float(p[1])) for p in self.waypoints))

    def problems(self) -> list[tuple[str, object, str]]:
        """``(name, value, message)`` for every invalid field."""
        found = []
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            message = f.metadata["check"](value)
            if message:
                found.append((f.name, value, message))
        return found


class HumanOperator:
    """Human operator on a 1-DOF haptic handle (docs/operators.md source 3).

    At call k the model

    1. advances the handle over ``[t_{k-1}, t_k]`` with the intent q* chosen at
       call k−1 and the force of the previous communication point, both held
       (no advance at the first call: the handle starts at rest at q = 0);
    2. perceives the pose and the force through the reaction delay: a ring of
       ``round(reaction_delay/h)`` samples, filled with the first sample at the
       first call;
    3. chooses the target (waypoints, then the goal) and the intent:
       θ_des = bearing − veer_max·min(1, |f|/f_sat), e = wrap(θ_des − θ),
       ω = clamp(K_θ·e, ±ω_max), v* = v_max·max(0, cos e)·min(1, d/slow_radius),
       q* = v*/g; once within goal_tolerance of the goal, v* = 0 and ω = 0;
       unblocking (:meth:`_unblock`, off for patience = inf): once the
       perceived |f| has stayed above unblock_force for longer than patience,
       the offset of θ_des from the bearing leaves the habit and moves at
       unblock_rate to unblock_max on the veer side (after another patience
       blocked there, to the other side), and back to the habit once |f| has
       stayed below the threshold for unblock_release;
    4. returns v_ref = clamp(g·q + n_v, ±v_max), ω_ref = clamp(ω + n_ω, ±ω_max).

    The handle obeys m_d·q̈ = k_h·(q* − q) − (b_h + b_d)·q̇ + f. The force acts on
    the handle mechanically, without the reaction delay: the arm impedance is
    passive. (Delaying it by 0.2 s makes the k_v = 25 loop unstable.) The
    linear part is integrated exactly (matrix exponential, closed form for the
    2×2 system), so it is stable and accurate for any h: explicit Euler at
    h = 0.01 s would not be (ω_n = √(k_h/m_d) ≈ 31.6 rad/s). The whole step is
    taken at once when the handle starts and ends it inside its workspace and
    h·ω_n <= 0.5; otherwise in sub-steps of at most :data:`HANDLE_SUBSTEP`,
    after each of which q is clamped to ±q_max and q̇ zeroed at the stop.

    The noise is an Ornstein–Uhlenbeck process with standard deviation
    noise_v / noise_omega and correlation time noise_tau, sampled exactly on
    a grid of noise_step seconds from the first call and held between
    samples: neither its statistics nor its realisation depend on h.

    Parameters
    ----------
    params : HumanParameters
        Model parameters.
    v_max : float
        Largest admissible |v_ref| of the robot (m/s); v* = v_max when aligned.
    """

    __slots__ = (
        "params", "v_max", "_h", "_n_delay", "_phi", "_phi_sub", "_n_sub", "_started", "_k_prev",
        "_q", "_qd", "_q_star", "_ring_x", "_ring_y", "_ring_theta", "_ring_force", "_ring_i",
        "_target_i", "_done", "_rng", "_normals", "_normal_i", "_noise_a", "_noise_cv", "_noise_cw",
        "_nv", "_nw", "_noisy", "_v_star", "_calls", "_noise_m", "_noise_rate", "_whole_steps",
        "_blocked", "_free", "_held", "_unblocking", "_turn", "_turn_side",
        "_local", "_ticks", "_dt", "_tick", "_v_rx", "_energy", "_dissipated", "_rendered", "_q_enc",
    )

    def __init__(self, params: HumanParameters, *, v_max: float):
        if not (math.isfinite(v_max) and v_max >= 0.0):
            raise ValueError(f"v_max must be a finite speed >= 0 (m/s), got {v_max!r}")
        self.params = params
        self.v_max = float(v_max)
        self._h = None
        self._local = None

    # -- the local rendering loop (docs/operators.md, "A device that renders locally") ------
    @property
    def renders_locally(self) -> bool:
        """Whether the device renders the force itself at its rate (:meth:`render_locally`)."""
        return self._local is not None

    @property
    def steps_in_c(self) -> bool:
        """Whether the C fleet (orchestrator.operators.fleet) can step this model: it has neither
        the local rendering loop nor the hands-off handle (k_h = 0)."""
        return not self.renders_locally and self.params.k_h > 0.0

    def render_locally(self, device) -> None:
        """Tell the model, once before :meth:`reset`, that its device renders the force itself.

        ``device`` has ``k_v`` (N*s/m), ``f_max`` (N, inf: no saturation), ``rate`` (Hz) and
        ``tdpa`` (bool: the passivity observer and controller at the device rate); None goes
        back to the force given at each step. From then on, before each :meth:`step`, the
        station calls :meth:`receive` with the filter's output as it holds it, and
        :meth:`step`'s ``force`` is the filter's force as received: only its sign is used (the
        side the filter cuts on; 0: no cut). :attr:`rendered` gives what the device did.
        """
        if device is not None and not (math.isfinite(device.rate) and device.rate > 0):
            raise ValueError(f"device rate = {device.rate!r} Hz: a local rendering loop needs a rate > 0")
        self._local = device
        self._h = None

    def receive(self, v_new: float) -> None:
        """The filter's output v_new (m/s) as the station last received it, for the coming step."""
        self._v_rx = float(v_new)

    @property
    def rendered(self) -> tuple[float, float, float, float]:
        """Of the last step's device ticks: the force requested and felt at the last tick (N),
        the smallest observed energy (J, 0 without tdpa) and the energy dissipated so far (J)."""
        return self._rendered

    # -- handle discretisation ------------------------------------------------
    def _transition(self, dt: float) -> tuple[float, float, float, float]:
        """exp(A·dt) for A = [[0, 1], [−k_h/m_d, −(b_h + b_d)/m_d]], in closed form.

        With s = tr(A)/2 and M = A − s·I, M² = δ·I with δ = s² − det(A), so
        exp(A·dt) = e^{s·dt}·(c·I + σ·M), where (c, σ) are (cosh, sinh/√δ),
        (cos, sin/√−δ) or (1, dt) for δ > 0, δ < 0, δ = 0.
        """
        p = self.params
        a21 = -p.k_h / p.m_d
        a22 = -(p.b_h + p.b_d) / p.m_d
        s = 0.5 * a22
        delta = s * s + a21  # s² − det(A), det(A) = −a21
        if delta > 0.0:
            r = math.sqrt(delta)
            c, sig = math.cosh(r * dt), math.sinh(r * dt) / r
        elif delta < 0.0:
            r = math.sqrt(-delta)
            c, sig = math.cos(r * dt), math.sin(r * dt) / r
        else:
            c, sig = 1.0, dt
        e = math.exp(s * dt)
        # M = [[−s, 1], [a21, a22 − s]]
        return (e * (c - sig * s), e * sig, e * sig * a21, e * (c + sig * (a22 - s)))

    def reset(self, h: float) -> None:
        """Reset the handle, the delay ring, the target and the noise generator.

        Parameters
        ----------
        h : float
            Communication step (s).
        """
        h = _check_step(h)
        p = self.params
        self._h = h
        self._n_delay = int(round(p.reaction_delay / h))
        n = max(1, math.ceil(h / HANDLE_SUBSTEP - 1e-9))
        self._n_sub = n
        self._phi = self._transition(h)
        self._phi_sub = self._transition(h / n)
        # h·ω_n = 0.32 for the defaults at h = 0.01 s: about 1/20 of a period
        self._whole_steps = h * math.sqrt(p.k_h / p.m_d) <= 0.5
        self._started = False
        self._k_prev = 0
        self._q = 0.0
        self._qd = 0.0
        self._q_star = 0.0
        size = max(1, self._n_delay)
        self._ring_x = [0.0] * size
        self._ring_y = [0.0] * size
        self._ring_theta = [0.0] * size
        self._ring_force = [0.0] * size
        self._ring_i = 0
        self._target_i = 0
        self._done = False
        self._rng = np.random.default_rng(p.seed)
        self._normals = []
        self._normal_i = 0
        self._noisy = p.noise_v > 0.0 or p.noise_omega > 0.0
        a = math.exp(-p.noise_step / p.noise_tau) if p.noise_tau > 0.0 else 0.0
        self._noise_a = a
        b = math.sqrt(1.0 - a * a)
        self._noise_cv = p.noise_v * b
        self._noise_cw = p.noise_omega * b
        self._nv = 0.0
        self._nw = 0.0
        self._noise_rate = h / p.noise_step
        self._noise_m = 0
        self._calls = 0
        self._v_star = 0.0
        self._blocked = 0
        self._free = 0
        self._held = 0
        self._unblocking = False
        self._turn = 0.0
        self._turn_side = -1.0 if p.veer_max < 0.0 else 1.0
        if self._local is not None:
            # device ticks per step: h/ticks is the device's period, h rounded to whole ticks
            self._ticks = max(1, round(h * self._local.rate))
            self._dt = h / self._ticks
            n_tick = max(1, math.ceil(self._dt / HANDLE_SUBSTEP - 1e-9))
            self._tick = (n_tick, self._dt / n_tick, self._transition(self._dt / n_tick))
            self._v_rx = 0.0
            self._energy = 0.0
            self._dissipated = 0.0
            self._rendered = (0.0, 0.0, 0.0, 0.0)
            self._q_enc = 0.0

    @property
    def handle_position(self) -> float:
        """Handle position q (m) after the last step."""
        return self._q

    @property
    def intended_speed(self) -> float:
        """Intended speed v* (m/s) chosen at the last step."""
        return self._v_star

    @property
    def target_index(self) -> int:
        """Index of the current target: 0..len(waypoints)−1, then len(waypoints) for the goal."""
        return self._target_i

    def _normal(self) -> float:
        # Draw in blocks: one scalar draw per call costs more than the whole model step.
        i = self._normal_i
        if i >= len(self._normals):
            self._normals = self._rng.standard_normal(4096).tolist()
            i = 0
        self._normal_i = i + 1
        return self._normals[i]

    def _free_step(self, q: float, qd: float, force: float, dt: float) -> tuple[float, float]:
        """The handle without an arm spring (k_h = 0) over ``dt`` (s) with ``force`` (N) held, exactly:
        m_d·q̈ = −b·q̇ + f, b = b_h + b_d."""
        p = self.params
        a = -(p.b_h + p.b_d) / p.m_d
        u = force / p.m_d
        if a == 0.0:
            return q + qd * dt + 0.5 * u * dt * dt, qd + u * dt
        c = math.expm1(a * dt) / a  # ∫_0^dt e^{a s} ds
        return q + c * qd + u * (c - dt) / a, qd + a * c * qd + u * c

    def _advance_free(self, force: float, dt: float, n: int) -> None:
        """:meth:`_advance_handle` for k_h = 0: ``n`` sub-steps of ``dt`` (s), the stop after each."""
        q_max = self.params.q_max
        q, qd = self._q, self._qd
        for _ in range(n):
            q, qd = self._free_step(q, qd, force, dt)
            if q >= q_max:
                q, qd = q_max, 0.0
            elif q <= -q_max:
                q, qd = -q_max, 0.0
        self._q, self._qd = q, qd

    def _advance_local(self, side: float) -> float:
        """Advance the handle over the step in device ticks, the device rendering
        f = −k_v·(v_ref(t) − v_new received) on the cut's ``side`` (the received force's sign)
        from the handle's own command at each tick, saturated, then the passivity layer at the
        tick; each tick's force held over the tick. Returns the force felt at the last tick (N)."""
        p, dev = self.params, self._local
        g, v_max, k_v, f_max = p.g, self.v_max, dev.k_v, dev.f_max
        v_rx, nv, tdpa = self._v_rx, self._nv, dev.tdpa
        n_sub, dt_sub, (p11, p12, p21, p22) = self._tick
        q_max, k_h = p.q_max, p.k_h
        q, qd = self._q, self._qd
        energy, dissipated = self._energy, self._dissipated
        e_min = energy
        q_prev = self._q_enc  # the command position at the tick before
        req = felt = 0.0
        for _ in range(self._ticks):
            f = 0.0
            q_c = q + nv / g  # the handle as the command reads it: v_ref = g·q_c before the clamp
            if side != 0.0:
                v = g * q + nv
                v = v_max if v > v_max else (-v_max if v < -v_max else v)
                f = -k_v * (v - v_rx)
                if (side < 0.0 and f > 0.0) or (side > 0.0 and f < 0.0):
                    f = 0.0  # the cut only ever holds the command back: no force once below it
            req = f
            if f > f_max:
                f = f_max
            elif f < -f_max:
                f = -f_max
            if tdpa:
                # the port's motion: that of the command position v_ref/g, whose spring the force
                # is, over the tick before (docs/haptics.md, "The local loop")
                dq = q_c - q_prev
                work = f * dq  # J: f_j·q̇_j·dt, what the device would put into the handle
                if work > energy:
                    f = energy / dq
                    dissipated += work - energy
                    work = energy
                energy -= work
                if energy < e_min:
                    e_min = energy
            felt = f
            q_prev = q_c
            for _ in range(n_sub):
                if k_h == 0.0:
                    q, qd = self._free_step(q, qd, f, dt_sub)
                else:
                    q_eq = self._q_star + f / k_h
                    e = q - q_eq
                    q, qd = q_eq + p11 * e + p12 * qd, p21 * e + p22 * qd
                if q >= q_max:
                    q, qd = q_max, 0.0
                elif q <= -q_max:
                    q, qd = -q_max, 0.0
        self._q, self._qd, self._q_enc = q, qd, q_prev
        self._energy, self._dissipated = energy, dissipated
        self._rendered = (req, felt, e_min, dissipated)
        return felt

    def _advance_handle(self, force: float) -> None:
        p = self.params
        if p.k_h == 0.0:  # hands off: no equilibrium to relax to (q_eq = q* + f/k_h)
            self._advance_free(force, self._h / self._n_sub, self._n_sub)
            return
        q_max = p.q_max
        q_eq = self._q_star + force / p.k_h
        e = self._q - q_eq
        qd = self._qd
        p11, p12, p21, p22 = self._phi
        q_end = q_eq + p11 * e + p12 * qd
        if self._whole_steps and -q_max < q_end < q_max and -q_max < self._q < q_max:
            # Starts and ends inside the workspace, and a step is too short a
            # part of the handle's period to leave it and come back: one exact step.
            self._q = q_end
            self._qd = p21 * e + p22 * qd
            return
        p11, p12, p21, p22 = self._phi_sub
        q = self._q
        for _ in range(self._n_sub):
            e = q - q_eq
            q = q_eq + p11 * e + p12 * qd
            qd = p21 * e + p22 * qd
            # the stop: the handle rests exactly on it, its velocity absorbed
            if q >= q_max:
                q, qd = q_max, 0.0
            elif q <= -q_max:
                q, qd = -q_max, 0.0
        self._q = q
        self._qd = qd

    def _unblock(self, force: float, habit: float) -> float:
        """Advance the unblocking state by one step; the offset (rad) of θ_des from the bearing.

        ``force`` is the perceived |f| (N), ``habit`` the veer habit's offset (rad).
        """
        p = self.params
        h = self._h
        # the timers count steps: time is a step count times h
        if force > p.unblock_force:
            self._blocked += 1
            self._free = 0
        else:
            self._free += 1
        released = self._free * h >= p.unblock_release
        if released:
            self._blocked = 0
        if not self._unblocking:
            if self._blocked * h <= p.patience:
                return habit
            # blocked for longer than the patience: turn from where the habit stands
            self._unblocking = True
            self._turn = habit
            self._turn_side = -1.0 if p.veer_max < 0.0 else 1.0
            self._held = 0
        step = p.unblock_rate * h
        turn = self._turn
        target = habit if released else self._turn_side * p.unblock_max
        if turn < target - step:
            turn += step
        elif turn > target + step:
            turn -= step
        elif released:
            self._unblocking = False
            turn = habit
        else:
            turn = target
            if force > p.unblock_force:
                self._held += 1
                if self._held * h > p.patience:
                    # still blocked on this side: a person tries the other
                    self._turn_side = -self._turn_side
                    self._held = 0
        self._turn = turn
        return turn

    def step(self, k: int, t: float, x: float, y: float, theta: float,
             v: float, omega: float, force: float) -> tuple[float, float]:
        """Return ``(v_ref, omega_ref)`` (m/s, rad/s); see the class docstring.

        Parameters
        ----------
        k : int
            Step index; must grow by one per call after the first.
        t : float
            Communication time (s); unused, the model counts calls.
        x, y : float
            Robot position (m).
        theta : float
            Robot heading (rad).
        v, omega : float
            Robot speeds (m/s, rad/s); unused by this model.
        force : float
            Haptic force of the previous communication point (N).
        """
        if self._h is None:
            raise SourceError("HumanOperator.step called before reset(h)")
        p = self.params
        n_delay = self._n_delay
        if self._started:
            if k != self._k_prev + 1:
                raise SourceError(f"human-operator model called at step {k} after step {self._k_prev}; "
                                  "it must be called at every communication point")
            if self._local is None:
                self._advance_handle(force)
            else:
                force = self._advance_local(force)  # what the operator perceives: the force felt
        else:
            self._started = True
            if self._local is not None:
                force = 0.0  # nothing rendered yet
            if n_delay:
                for ring, value in ((self._ring_x, x), (self._ring_y, y),
                                    (self._ring_theta, theta), (self._ring_force, force)):
                    for j in range(n_delay):
                        ring[j] = value
            if self._noisy:
                self._nv = p.noise_v * self._normal()
                self._nw = p.noise_omega * self._normal()
            if self._local is not None:
                self._q_enc = self._q + self._nv / p.g  # the command position the first tick starts from
        self._k_prev = k
        self._calls += 1

        # Perception through the reaction delay.
        if n_delay:
            i = self._ring_i
            px = self._ring_x[i]
            py = self._ring_y[i]
            ptheta = self._ring_theta[i]
            pforce = self._ring_force[i]
            self._ring_x[i] = x
            self._ring_y[i] = y
            self._ring_theta[i] = theta
            self._ring_force[i] = force
            i += 1
            self._ring_i = 0 if i == n_delay else i
        else:
            px, py, ptheta, pforce = x, y, theta, force

        # Intent.
        omega_int = 0.0
        v_star = 0.0
        if not self._done:
            waypoints = p.waypoints
            n_wp = len(waypoints)
            ti = self._target_i
            while ti < n_wp:
                tx, ty = waypoints[ti]
                if math.hypot(tx - px, ty - py) > p.waypoint_tolerance:
                    break
                ti += 1
            self._target_i = ti
            if ti < n_wp:
                dx, dy = tx - px, ty - py
                dist = math.hypot(dx, dy)
                slow = 1.0
            else:
                dx, dy = p.goal[0] - px, p.goal[1] - py
                dist = math.hypot(dx, dy)
                slow = dist / p.slow_radius
                if slow > 1.0:
                    slow = 1.0
                if dist <= p.goal_tolerance:
                    self._done = True
            if not self._done:
                veer = abs(pforce) / p.f_sat
                if veer > 1.0:
                    veer = 1.0
                offset = p.veer_max * veer
                if p.patience != math.inf:
                    offset = self._unblock(abs(pforce), offset)
                err = math.remainder(math.atan2(dy, dx) - offset - ptheta, math.tau)
                omega_int = p.k_theta * err
                c = math.cos(err)
                if c > 0.0:
                    v_star = self.v_max * c * slow
        self._v_star = v_star
        self._q_star = v_star / p.g

        # Commands.
        v_ref = p.g * self._q
        omega_ref = omega_int
        if self._noisy:
            # grid index of the model time (calls since the first) * h
            m = int((self._calls - 1) * self._noise_rate + 1e-9)
            if m > self._noise_m:
                a = self._noise_a
                nv, nw = self._nv, self._nw
                for _ in range(m - self._noise_m):
                    nv = a * nv + self._noise_cv * self._normal()
                    nw = a * nw + self._noise_cw * self._normal()
                self._nv, self._nw = nv, nw
                self._noise_m = m
            v_ref += self._nv
            omega_ref += self._nw
        v_max = self.v_max
        if v_ref > v_max:
            v_ref = v_max
        elif v_ref < -v_max:
            v_ref = -v_max
        w_max = p.omega_max
        if omega_ref > w_max:
            omega_ref = w_max
        elif omega_ref < -w_max:
            omega_ref = -w_max
        return v_ref, omega_ref


def _human_parameters_table() -> dict[str, tuple[object, str, str]]:
    table = {}
    for f in dataclasses.fields(HumanParameters):
        default = None if f.default is dataclasses.MISSING else f.default
        if isinstance(default, tuple):
            default = list(default)
        table[f.name] = (default, f.metadata["unit"], f.metadata["doc"])
    return table
