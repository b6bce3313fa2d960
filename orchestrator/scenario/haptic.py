"""The ``[haptic]`` table (all robots) and ``[robots.haptic]`` (one robot): the passivity layer
and the haptic device each operator station renders the force on (docs/haptics.md).

The two tables merge key by key, the robot's over the scenario's (and ``[defaults.haptic]``
between them, as every robot key): ``device`` is one value, a name or a whole table, never
merged inside. Without either table a robot has no haptic settings (None) and runs the paper's
law exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .keys import Key

#: The passivity layers ``passivity`` names; "wave" is refused until it is built.
PASSIVITY_MODES = ("none", "tdpa")
#: Named devices; a table gives a device of one's own.
DEVICE_NAMES = ("none", "falcon")

#: Keys of ``[haptic]`` and ``[robots.haptic]``.
HAPTIC_KEYS: dict[str, Key] = {
    "passivity": Key("none", "", "string", '"none" (the paper\'s force, unchanged) or "tdpa" (a time-domain '
                                           "passivity observer and controller on the handle port), "
                                           "docs/haptics.md"),
    "device": Key("none", "", "string or table", '"none" (ideal: no saturation), "falcon" (Novint Falcon, '
                                                 "8.0 N) or { f_max, stiffness, damping, workspace, rate }, "
                                                 "docs/haptics.md"),
}

#: Keys of a ``device`` given as a table.
DEVICE_KEYS: dict[str, Key] = {
    "f_max": Key(None, "N", "float", "largest force the device renders, > 0, may be inf; required"),
    "stiffness": Key(None, "N/m", "float", "largest stiffness it renders stably, > 0; optional"),
    "damping": Key(None, "N*s/m", "float", "largest damping it renders stably, > 0; optional"),
    "workspace": Key(None, "m", "float", "handle travel, +- this from the centre, > 0; optional"),
    "rate": Key(None, "Hz", "float", "its servo (force update) rate, > 0; optional; with a rate the device "
                                     "renders the force itself at it (docs/haptics.md, \"The local loop\")"),
}


@dataclass(frozen=True)
class Device:
    """A haptic device: ``f_max`` (N, inf: never saturates), ``stiffness`` (N/m), ``damping``
    (N*s/m), ``workspace`` (m, +- handle travel) and ``rate`` (Hz); None where not known."""

    name: str = "none"
    f_max: float = math.inf
    stiffness: float | None = None
    damping: float | None = None
    workspace: float | None = None
    rate: float | None = None

    @property
    def saturates(self) -> bool:
        """Whether the device cuts the force at a finite f_max."""
        return math.isfinite(self.f_max)


#: The ideal device: every force rendered as asked.
NO_DEVICE = Device()
#: The Novint Falcon, as CHAI3D 3.0 describes it (CFalconDevice.cpp): 8.0 N, 3000 N/m, 20 N*s/m,
#: a workspace of 0.04 m radius; 1 kHz, the rate of Novint's servo loop. Novint's spec sheet says
#: "over 2 lbf" (8.9 N) and a 4 x 4 x 4 inch workspace. docs/haptics.md, "Devices".
FALCON = Device("falcon", f_max=8.0, stiffness=3000.0, damping=20.0, workspace=0.04, rate=1000.0)
DEVICES = {"none": NO_DEVICE, "falcon": FALCON}


@dataclass(frozen=True)
class HapticConfig:
    """One robot's haptic settings: ``passivity`` ("none" | "tdpa") and its ``device``."""

    passivity: str = "none"
    device: Device = field(default_factory=Device)

    @property
    def plain(self) -> bool:
        """Whether the force is the paper's, unchanged (no layer, an ideal device that does not
        render the force itself at a rate of its own)."""
        return self.passivity == "none" and not self.device.saturates and self.device.rate is None

    def table(self) -> dict:
        """The settings as a ``[robots.haptic]`` table that loads back to them (replay.toml)."""
        d = self.device
        if d.name in DEVICES and DEVICES[d.name] == d:
            device = d.name
        else:
            device = {k: getattr(d, k) for k in DEVICE_KEYS if getattr(d, k) is not None}
        return {"passivity": self.passivity, "device": device}


def parse_haptic(table, prefix: str, c) -> dict:
    """The keys a ``[haptic]`` table (``prefix`` is ``haptic.`` or ``robots[i].haptic.``) gives,
    parsed: {"passivity": str, "device": Device}, only those given; None for no table.
    Problems go to collector ``c``."""
    if table is None:
        return None
    if not isinstance(table, dict):
        c.add(prefix.rstrip("."), table, 'must be a table: [haptic] passivity = "tdpa", device = "falcon"')
        return {}
    c.unknown(table, HAPTIC_KEYS, prefix)
    out = {}
    if "passivity" in table:
        mode = table["passivity"]
        if mode == "wave":
            c.add(prefix + "passivity", mode, 'wave variables are not built yet; use "tdpa" (or "none")')
        elif mode not in PASSIVITY_MODES:
            c.add(prefix + "passivity", mode, f"must be one of {list(PASSIVITY_MODES)}")
        else:
            out["passivity"] = mode
    if "device" in table:
        device = _device(table["device"], prefix + "device", c)
        if device is not None:
            out["device"] = device
    return out


def _device(value, key: str, c) -> Device | None:
    if isinstance(value, str):
        if value in DEVICES:
            return DEVICES[value]
        from .keys import did_you_mean

        c.add(key, value, f"unknown device; {did_you_mean(value, DEVICE_NAMES, 'known devices: ' + str(list(DEVICE_NAMES)))} "
                          "Or give a table: { f_max = 8.0, workspace = 0.04, rate = 1000 } (N, m, Hz)")
        return None
    if not isinstance(value, dict):
        c.add(key, value, f"must be one of {list(DEVICE_NAMES)} or a table "
                          "{ f_max = 8.0, stiffness = 3000, damping = 20, workspace = 0.04, rate = 1000 } "
                          "(N, N/m, N*s/m, m, Hz)")
        return None
    c.unknown(value, DEVICE_KEYS, key + ".")
    n = len(c.problems)
    f_max = c.key(value, "f_max", DEVICE_KEYS, key + ".", minimum=0.0, strict=True, allow_inf=True)
    rest = {name: (c.key(value, name, DEVICE_KEYS, key + ".", minimum=0.0, strict=True) if name in value else None)
            for name in ("stiffness", "damping", "workspace", "rate")}
    if len(c.problems) > n:
        return None
    return Device("custom", f_max=f_max, **rest)


def combine(scenario: dict | None, robot: dict | None) -> HapticConfig | None:
    """A robot's settings: the keys of its own table over those of the scenario's; None when
    neither table is given (the paper's law, bit for bit)."""
    if scenario is None and robot is None:
        return None
    merged = {**(scenario or {}), **(robot or {})}
    return HapticConfig(merged.get("passivity", HAPTIC_KEYS["passivity"].default), merged.get("device", NO_DEVICE))
