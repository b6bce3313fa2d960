"""A force-feedback joystick or wheel through the Linux evdev force-feedback API.

One constant-force effect (``FF_CONSTANT``) is uploaded and started when the
device opens; each :meth:`LinuxFFDevice.render` updates that same effect's level
(an ``EVIOCSFF`` upload with the effect's id), and :meth:`LinuxFFDevice.close`
stops and erases it. The level is round(0x7fff * f' / F), f' the force f (N)
clipped to min(F, f_max), F the device's full-scale force ``max_force_N`` (N; the
welcome's f_max when not given), in the kernel's range -0x7fff..0x7fff
(``struct ff_constant_effect.level``, s16).

Every ``refresh_s`` s of the station's clock (10 s by default) the effect is sent
again, uploaded and played, whether its level changed or not: some wheels drop an
"infinite" effect (replay length 0) after about 65 s, and some drivers end one of
length 0xffff 65 s after its last upload. The refresh happens in the next
:meth:`~LinuxFFDevice.render` or :meth:`~LinuxFFDevice.axes` call once it is due
(the station calls axes at every command, 50 times a second).

Direction (``struct ff_effect.direction``, 0..0xffff for 0..360 degrees, see the
kernel's Documentation/input/ff.rst: 0x0000 "down", 0x4000 "left", 0x8000 "up",
0xc000 "right"). The kernel's own mixer for simple devices (ff-memless) turns a
constant effect of level L and direction d into the components
x = L sin(d), y = -L cos(d) in the axes' raw units, where +x is right and +y is
toward the person (stick pulled back). So:

- :data:`DIRECTION_STICK` (0x0000, the default) puts the force on the stick's y
  axis: L > 0 pushes the stick forward (-y, toward +v), L < 0 pulls it back;
- :data:`DIRECTION_WHEEL` (0x4000) puts it on the x axis, a wheel's rim:
  L > 0 turns the rim to the right.

Drivers of devices with their own effect memory (HID PID wheels, ...) may read
the direction otherwise; ``invert_force=True`` flips the sign if the device
pushes the wrong way. None of this has been checked on a real device (see
docs/devices.md).

The axes are read with ``EVIOCGABS`` (``InputDevice.absinfo``), the kernel's
latest value of each axis, so no event loop is needed; each is normalised from
its [min, max] to -1..1 around the middle, with the driver's ``flat`` as a dead
zone.

The ``evdev`` package is imported when the device opens, not with this module,
so that the rest of the project works without it.
"""
from __future__ import annotations

import errno
import math
import time

from .base import DeviceError, ForceDevice, check_max_force, force_fraction

#: the largest |level| of a constant effect (struct ff_constant_effect.level is s16)
FF_LEVEL_MAX = 0x7FFF
#: effect direction that puts the force on a stick's forward/back (y) axis
DIRECTION_STICK = 0x0000
#: effect direction that puts the force on the x axis (a wheel's rim)
DIRECTION_WHEEL = 0x4000
#: s of the station's clock between two re-sends of the effect
REFRESH_S = 10.0

_INSTALL = "pip install 'lvca-cosim[devices]' (or pip install evdev); it needs Linux"


def ff_level(force_N: float, full_scale_N: float, invert: bool = False, limit_N: float = math.inf) -> int:
    """The constant effect's level for force_N (N) on a device of full scale full_scale_N (N).

    round(0x7fff * f / full scale), f first clipped to +-limit_N (N, the welcome's f_max),
    the level to -0x7fff..0x7fff; negated when ``invert``.
    """
    level = int(round(FF_LEVEL_MAX * force_fraction(force_N, full_scale_N, limit_N)))
    return -level if invert else level


def normalise(info, sign: int = 1) -> float:
    """An absolute axis' value as -1..1 (dimensionless), times ``sign`` (+1 or -1).

    ``info`` is an evdev ``AbsInfo`` (value, min, max, fuzz, flat, resolution, raw
    units). The middle of [min, max] gives 0, either end +-1; within ``flat`` of the
    middle gives 0, and the rest of the travel is rescaled so that the output is
    continuous. Values beyond [min, max] are clipped.
    """
    centre = 0.5 * (info.min + info.max)
    half = 0.5 * (info.max - info.min)
    flat = min(max(float(info.flat), 0.0), half)
    offset = info.value - centre
    if abs(offset) <= flat:
        return 0.0
    travel = half - flat
    x = 1.0 if travel <= 0.0 else min((abs(offset) - flat) / travel, 1.0)
    return sign * math.copysign(x, offset)


def parse_axis(spec: str, ecodes) -> tuple[int, int]:
    """``"ABS_Y"`` or ``"-ABS_Y"`` (negated) -> (evdev axis code, sign)."""
    sign, name = (-1, spec[1:]) if spec.startswith("-") else (1, spec)
    code = getattr(ecodes, name, None)
    if not name.startswith("ABS_") or not isinstance(code, int):
        raise ValueError(f"axis {spec!r} is not an absolute axis: give an evdev name such as "
                         "ABS_X, ABS_Y, ABS_RX, ABS_RZ, with a leading '-' to negate it")
    return code, sign


class LinuxFFDevice(ForceDevice):
    """A force-feedback joystick or wheel at ``path`` (``/dev/input/eventN``).

    Parameters
    ----------
    path : str
        The device's event file (``/dev/input/by-id/...-event-joystick`` works too).
    v_axis, omega_axis : str
        The axes read as v and omega, evdev names, a leading ``-`` negates. The
        defaults suit a joystick: stick forward (-y raw) is +v, stick left (-x raw)
        is +omega (a counter-clockwise turn).
    direction : int
        The effect's direction, 0..0xffff (:data:`DIRECTION_STICK`, :data:`DIRECTION_WHEEL`).
    invert_force : bool
        Negate every level, for a driver that pushes the other way.
    effect_ms : int
        The effect's replay length (ms), 0..0xffff; 0 is "until stopped" in the
        Linux API. Old kernels' HID PID driver passed 0 on as a zero duration:
        with such a wheel use 0xffff (the refresh keeps it going).
    max_force_N : float or None
        The force (N) the device pushes at full scale (level 0x7fff), > 0; None
        (the default): not known, the welcome's f_max is the full scale.
    refresh_s : float or None
        s of ``clock`` between two re-sends of the effect (upload and play), > 0;
        None never re-sends.
    clock : callable
        The station's clock (s), ``time.monotonic``; tests inject their own.
    """

    def __init__(self, path: str, v_axis: str = "-ABS_Y", omega_axis: str = "-ABS_X",
                 direction: int = DIRECTION_STICK, invert_force: bool = False, effect_ms: int = 0,
                 max_force_N: float | None = None, refresh_s: float | None = REFRESH_S, clock=time.monotonic):
        if not 0 <= int(direction) <= 0xFFFF:
            raise ValueError(f"direction = {direction!r} must lie in 0..0xffff (0..360 degrees)")
        if not 0 <= int(effect_ms) <= 0xFFFF:
            raise ValueError(f"effect_ms = {effect_ms!r} must lie in 0..65535 ms (0: until stopped)")
        if refresh_s is not None and not (math.isfinite(refresh_s) and refresh_s > 0):
            raise ValueError(f"--ff-refresh {refresh_s!r} must be a positive number of s (0 on the command "
                             "line: never re-send the effect)")
        self.name = self.path = str(path)
        self.axis_specs = (v_axis, omega_axis)
        self.direction = int(direction)
        self.invert_force = bool(invert_force)
        self.effect_ms = int(effect_ms)
        self.max_force_N = check_max_force(max_force_N)
        self.refresh_s = None if refresh_s is None else float(refresh_s)
        self.clock = clock
        self._dev = None
        self._ecodes = None
        self._effect = None
        self._id: int | None = None
        self._level = 0
        self._sent = 0.0  # s of clock: when the effect was last played
        #: the effect's re-sends so far
        self.refreshes = 0
        self._axes: list[tuple[int, int]] = []

    # -- opening ------------------------------------------------------------------

    def open(self) -> None:
        if self._dev is not None:
            return
        try:
            import evdev
        except ImportError as exc:
            raise DeviceError(f"{self.path}: the force-feedback device needs the Python package "
                              f"'evdev', which cannot be imported ({exc}): {_INSTALL}") from None
        try:
            dev = evdev.InputDevice(self.path)
        except FileNotFoundError:
            raise DeviceError(f"{self.path}: no such input device; list them with "
                              "'ls -l /dev/input/by-id/' or 'python -m evdev.evtest' and pass "
                              "the joystick's event file with --device") from None
        except PermissionError:
            raise DeviceError(_permission(self.path, "open")) from None
        try:
            self._setup(evdev, dev)
        except BaseException:
            self._dev = self._effect = self._id = None
            dev.close()
            raise

    def _setup(self, evdev, dev) -> None:
        ecodes = evdev.ecodes
        caps = dev.capabilities(absinfo=False)
        label = f"{self.path} ({getattr(dev, 'name', '?')})"
        ff_codes = caps.get(ecodes.EV_FF, [])
        if ecodes.FF_CONSTANT not in ff_codes:
            has = ", ".join(_names(ecodes, ecodes.EV_FF, ff_codes)) or "none"
            raise DeviceError(f"{label} has no constant-force effect (FF_CONSTANT); its force-feedback "
                              f"capabilities: {has}. Use a force-feedback joystick or wheel (one that "
                              "'fftest' can push with a constant force), or --device null to drive "
                              "without force feedback")
        abs_codes = caps.get(ecodes.EV_ABS, [])
        axes = []
        for spec in self.axis_specs:
            try:
                code, sign = parse_axis(spec, ecodes)
            except ValueError as exc:
                raise DeviceError(f"{label}: {exc}") from None
            if code not in abs_codes:
                has = ", ".join(_names(ecodes, ecodes.EV_ABS, abs_codes)) or "none"
                raise DeviceError(f"{label} has no axis {spec.lstrip('-')}; its axes: {has}. "
                                  "Choose others with --v-axis / --omega-axis")
            info = dev.absinfo(code)
            if not info.max > info.min:
                raise DeviceError(f"{label}: axis {spec.lstrip('-')} has the empty range "
                                  f"[{info.min}, {info.max}]; choose another axis")
            axes.append((code, sign))
        ff = evdev.ff
        effect = ff.Effect(
            ecodes.FF_CONSTANT, -1, self.direction,
            ff.Trigger(0, 0), ff.Replay(self.effect_ms, 0),
            ff.EffectType(ff_constant_effect=ff.Constant(0, ff.Envelope(0, 0, 0, 0))))
        try:
            effect_id = dev.upload_effect(effect)
        except OSError as exc:
            if exc.errno in (errno.EBADF, errno.EACCES, errno.EPERM):  # opened read-only
                raise DeviceError(_permission(self.path, "write to")) from None
            raise DeviceError(f"{label} refused the constant-force effect ({exc}); check that "
                              "'fftest' works on it, or use --device null") from None
        effect.id = effect_id
        self._dev, self._ecodes, self._effect, self._id = dev, ecodes, effect, effect_id
        self._axes, self._level = axes, 0
        try:
            dev.write(ecodes.EV_FF, effect_id, 1)
        except OSError:
            raise DeviceError(_permission(self.path, "write to")) from None
        self._sent = self.clock()

    # -- use ----------------------------------------------------------------------

    def axes(self) -> tuple[float, float]:
        dev = self._opened()
        try:
            v, omega = (normalise(dev.absinfo(code), sign) for code, sign in self._axes)
        except OSError as exc:
            raise DeviceError(_lost(self.path, exc)) from None
        if self._due():
            self._send(self._level, play=True)
        return v, omega

    def render(self, force_N: float, f_max_N: float) -> None:
        self._opened()
        level = ff_level(force_N, self.full_scale(f_max_N), self.invert_force, limit_N=f_max_N)
        due = self._due()
        if level == self._level and not due:
            return  # no ioctl 50 times a second for an unchanged force
        self._send(level, play=due)

    def _due(self) -> bool:
        return self.refresh_s is not None and self.clock() - self._sent >= self.refresh_s

    def _send(self, level: int, play: bool) -> None:
        """Upload the effect at ``level``; ``play``: start it again too (the refresh)."""
        dev = self._opened()
        self._effect.u.ff_constant_effect.level = level
        try:
            dev.upload_effect(self._effect)
            if play:
                dev.write(self._ecodes.EV_FF, self._id, 1)
        except OSError as exc:
            raise DeviceError(_lost(self.path, exc)) from None
        self._level = level
        if play:
            self._sent = self.clock()
            self.refreshes += 1

    def close(self) -> None:
        dev, effect_id = self._dev, self._id
        if dev is None:
            return
        self._dev = self._effect = self._id = None
        try:
            dev.write(self._ecodes.EV_FF, effect_id, 0)
            dev.erase_effect(effect_id)
        except OSError:
            pass  # an unplugged device: the kernel drops its effects with the file
        finally:
            dev.close()

    def _opened(self):
        if self._dev is None:
            raise DeviceError(f"{self.path} is not open: use it in a 'with' block or call open() first")
        return self._dev


def _names(ecodes, ev_type: int, codes) -> list[str]:
    """evdev names of the codes of event type ``ev_type``; the number where none is known."""
    by_code = ecodes.bytype.get(ev_type, {})
    names = []
    for code in codes:
        name = by_code.get(code, str(code))
        if isinstance(name, (tuple, list)):  # aliases such as FF_EFFECT_MIN for FF_RUMBLE
            name = min(name, key=lambda n: ("_MIN" in n or "_MAX" in n, n))
        names.append(name)
    return names


def _lost(path: str, exc: OSError) -> str:
    return f"{path} stopped answering ({exc}): was it unplugged? Plug it in and start the station again"


def _permission(path: str, verb: str) -> str:
    return (f"{path}: no permission to {verb} the device (force feedback needs read and write "
            "access). Add yourself to the group that owns it, usually 'input' (sudo usermod -aG "
            "input $USER, then log in again), or give it a udev rule; see docs/devices.md")
