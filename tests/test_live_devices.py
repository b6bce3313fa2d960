"""Force-feedback devices (orchestrator.live.devices) without hardware.

The ``evdev`` package is replaced by a fake module in ``sys.modules``: its ``ff``
structures are ctypes structures laid out as the kernel's ``struct ff_effect``
(linux/input.h), its ``InputDevice`` records every upload, write, erase and close.
So these tests check the exact effects the device would send to the kernel, and
nothing about a real device.
"""
from __future__ import annotations

import ctypes
import json
import math
import subprocess
import sys
import threading
import types
from collections import namedtuple

import pytest
from hypothesis import given, strategies as st

from orchestrator.live.devices import DeviceError, LinuxFFDevice, NullDevice, ff_level, force_fraction
from orchestrator.live.devices.linux_ff import DIRECTION_WHEEL, normalise
from orchestrator.live.devices import station

AbsInfo = namedtuple("AbsInfo", "value min max fuzz flat resolution")
EV_ABS, EV_FF = 0x03, 0x15
ABS_X, ABS_Y, ABS_Z, ABS_RZ = 0x00, 0x01, 0x02, 0x05
FF_RUMBLE, FF_PERIODIC, FF_CONSTANT, FF_GAIN = 0x50, 0x51, 0x52, 0x60


# -- the fake evdev ------------------------------------------------------------------

class _Strict(ctypes.Structure):
    """A ctypes structure that refuses field names it does not have (ctypes does not)."""

    def __init__(self, *args, **kwargs):
        unknown = set(kwargs) - {name for name, _ in self._fields_}
        if unknown:
            raise AttributeError(f"{type(self).__name__} has no field {sorted(unknown)}")
        super().__init__(*args, **kwargs)


class Trigger(_Strict):
    _fields_ = [("button", ctypes.c_uint16), ("interval", ctypes.c_uint16)]


class Replay(_Strict):
    _fields_ = [("length", ctypes.c_uint16), ("delay", ctypes.c_uint16)]


class Envelope(_Strict):
    _fields_ = [("attack_length", ctypes.c_uint16), ("attack_level", ctypes.c_uint16),
                ("fade_length", ctypes.c_uint16), ("fade_level", ctypes.c_uint16)]


class Constant(_Strict):
    _fields_ = [("level", ctypes.c_int16), ("ff_envelope", Envelope)]


class Rumble(_Strict):
    _fields_ = [("strong_magnitude", ctypes.c_uint16), ("weak_magnitude", ctypes.c_uint16)]


class EffectType(ctypes.Union):
    _fields_ = [("ff_constant_effect", Constant), ("ff_rumble_effect", Rumble),
                ("_largest", ctypes.c_uint8 * 32)]  # the kernel's union (periodic) is 32 bytes


class Effect(_Strict):
    _fields_ = [("type", ctypes.c_uint16), ("id", ctypes.c_int16), ("direction", ctypes.c_uint16),
                ("ff_trigger", Trigger), ("ff_replay", Replay), ("u", EffectType)]


class FakeInputDevice:
    """One /dev/input/eventN of ``FAKE_DEVICES``; records what the driver would receive."""

    def __init__(self, path):
        spec = FAKE_DEVICES.get(path)
        if spec is None:
            raise FileNotFoundError(2, "No such file or directory", path)
        if spec.get("denied"):
            raise PermissionError(13, "Permission denied", path)
        self.path, self.name, self.spec = path, spec.get("name", "Fake stick"), spec
        self.calls, self.effects, self.closed = [], {}, False
        OPENED.append(self)

    def capabilities(self, verbose=False, absinfo=True):
        caps = {EV_FF: list(self.spec["ff"])}
        axes = self.spec["abs"]
        caps[EV_ABS] = [(code, AbsInfo(*info)) for code, info in axes.items()] if absinfo else list(axes)
        return caps

    def absinfo(self, code):
        if self.spec.get("unplugged"):
            raise OSError(19, "No such device")
        return AbsInfo(*self.spec["abs"][code])

    def upload_effect(self, effect):
        self._alive()
        if self.spec.get("read_only") == "upload":
            raise OSError(9, "Bad file descriptor")
        copy = Effect.from_buffer_copy(memoryview(effect).tobytes())  # what the ioctl gets
        received = _fields(copy)
        if copy.id == -1:
            copy.id = len(self.effects)
        elif copy.id not in self.effects:
            raise OSError(22, "Invalid argument: no such effect id")
        self.effects[copy.id] = copy
        self.calls.append(("upload", received))
        return copy.id

    def write(self, etype, code, value):
        self._alive()
        if self.spec.get("read_only") == "write":
            raise OSError(9, "Bad file descriptor")
        self.calls.append(("write", etype, code, value))

    def erase_effect(self, effect_id):
        self._alive()
        del self.effects[effect_id]
        self.calls.append(("erase", effect_id))

    def close(self):
        self.closed = True
        self.calls.append(("close",))

    def _alive(self):
        if self.closed:
            raise OSError(9, "Bad file descriptor")

    def uploads(self):
        return [call[1] for call in self.calls if call[0] == "upload"]


def _fields(effect) -> dict:
    c = effect.u.ff_constant_effect
    return {"type": effect.type, "id": effect.id, "direction": effect.direction,
            "trigger": (effect.ff_trigger.button, effect.ff_trigger.interval),
            "replay": (effect.ff_replay.length, effect.ff_replay.delay), "level": c.level,
            "envelope": (c.ff_envelope.attack_length, c.ff_envelope.attack_level,
                         c.ff_envelope.fade_length, c.ff_envelope.fade_level)}


FAKE_DEVICES: dict[str, dict] = {}
OPENED: list[FakeInputDevice] = []


def _stick(**extra):
    spec = {"ff": [FF_CONSTANT, FF_PERIODIC, FF_GAIN],
            "abs": {ABS_X: [0, -32768, 32767, 16, 128, 0], ABS_Y: [0, -32768, 32767, 16, 128, 0]}}
    spec.update(extra)
    return spec


@pytest.fixture
def fake_evdev(monkeypatch):
    """A fake ``evdev`` in sys.modules, with a stick at /dev/input/event7."""
    ecodes = types.SimpleNamespace(
        EV_ABS=EV_ABS, EV_FF=EV_FF, ABS_X=ABS_X, ABS_Y=ABS_Y, ABS_Z=ABS_Z, ABS_RZ=ABS_RZ,
        FF_RUMBLE=FF_RUMBLE, FF_PERIODIC=FF_PERIODIC, FF_CONSTANT=FF_CONSTANT, FF_GAIN=FF_GAIN,
        bytype={EV_ABS: {ABS_X: "ABS_X", ABS_Y: "ABS_Y", ABS_Z: "ABS_Z", ABS_RZ: "ABS_RZ"},
                EV_FF: {FF_RUMBLE: ("FF_EFFECT_MIN", "FF_RUMBLE"), FF_PERIODIC: "FF_PERIODIC",
                        FF_CONSTANT: "FF_CONSTANT", FF_GAIN: "FF_GAIN"}})
    ff = types.SimpleNamespace(Trigger=Trigger, Replay=Replay, Envelope=Envelope, Constant=Constant,
                               Rumble=Rumble, EffectType=EffectType, Effect=Effect)
    module = types.ModuleType("evdev")
    module.ecodes, module.ff, module.InputDevice = ecodes, ff, FakeInputDevice
    monkeypatch.setitem(sys.modules, "evdev", module)
    FAKE_DEVICES.clear()
    OPENED.clear()
    FAKE_DEVICES["/dev/input/event7"] = _stick()
    return FAKE_DEVICES


def _opened(device: LinuxFFDevice) -> FakeInputDevice:
    return next(d for d in OPENED if d.path == device.path)


# -- levels and axes -----------------------------------------------------------------

@given(st.floats(-1e4, 1e4), st.floats(1e-3, 1e3), st.booleans())
def test_level_is_proportional_to_f_over_f_max_and_clipped(force, f_max, invert):
    level = ff_level(force, f_max, invert)
    exact = max(-0x7FFF, min(0x7FFF, 0x7FFF * force / f_max)) * (-1 if invert else 1)
    assert isinstance(level, int)
    assert abs(level - exact) <= 0.5
    assert -0x7FFF <= level <= 0x7FFF


@given(st.floats(-1e4, 1e4), st.floats(1e-3, 1e3), st.one_of(st.floats(0, 1e3), st.just(math.inf)),
       st.booleans())
def test_level_is_the_force_clipped_to_the_limit_over_the_full_scale(force, full_scale, limit, invert):
    """In newtons: f clipped to +-min(full scale, limit), over the device's own full scale."""
    level = ff_level(force, full_scale, invert, limit_N=limit)
    cap = min(full_scale, limit)
    exact = 0x7FFF * min(cap, max(-cap, force)) / full_scale * (-1 if invert else 1)
    assert abs(level - exact) <= 0.5
    assert force_fraction(force, full_scale, limit) == pytest.approx(exact / 0x7FFF * (-1 if invert else 1),
                                                                     abs=1e-12)


def test_a_device_renders_newtons_against_its_own_full_scale():
    """A 5 N device under a robot limited to 8 N: 4 N is 0.8 of full scale, 6 N and 20 N full;
    under a 2 N limit 3 N is 2 N, 0.4. A device that does not know its force scales by f_max."""
    known, unknown = NullDevice(max_force_N=5.0), NullDevice()
    for force, f_max, fraction, legacy in [(4.0, 8.0, 0.8, 0.5), (6.0, 8.0, 1.0, 0.75), (-20.0, 8.0, -1.0, -1.0),
                                           (3.0, 2.0, 0.4, 1.0), (-1.0, 2.0, -0.2, -0.5)]:
        known.render(force, f_max)
        unknown.render(force, f_max)
        assert known.last_fraction == pytest.approx(fraction) and unknown.last_fraction == pytest.approx(legacy)
    for bad in (0.0, -1.0, math.inf, math.nan, True):
        with pytest.raises(ValueError, match="--max-force"):
            NullDevice(max_force_N=bad)
    with pytest.raises(ValueError, match="--max-force"):
        LinuxFFDevice("/dev/input/event7", max_force_N=0.0)


def test_level_edges():
    assert ff_level(2.0, 2.0) == 0x7FFF and ff_level(-2.0, 2.0) == -0x7FFF
    assert ff_level(50.0, 2.0) == 0x7FFF and ff_level(-50.0, 2.0) == -0x7FFF  # s16 would wrap
    assert ff_level(1.0, 0.0) == 0  # no haptic gain: nothing to feel
    assert force_fraction(-0.5, 2.0) == -0.25
    for bad in [(math.nan, 1.0), (1.0, math.inf), (1.0, -1.0)]:
        with pytest.raises(ValueError, match="force"):
            ff_level(*bad)


def test_normalise_with_dead_zone():
    # 0..255 with flat 15: centre 127.5, half 127.5, live travel 112.5
    info = lambda value: AbsInfo(value, 0, 255, 0, 15, 0)
    assert normalise(info(255)) == 1.0 and normalise(info(0)) == -1.0
    assert normalise(info(128)) == 0.0 and normalise(info(142)) == 0.0  # |offset| 14.5 <= 15
    assert normalise(info(200)) == pytest.approx((72.5 - 15) / 112.5)
    assert normalise(info(200), -1) == pytest.approx(-(72.5 - 15) / 112.5)
    assert normalise(info(300)) == 1.0 and normalise(info(-40)) == -1.0  # beyond the range
    assert normalise(AbsInfo(-16384, -32768, 32767, 0, 0, 0)) == pytest.approx(-16383.5 / 32767.5)


# -- the evdev device ----------------------------------------------------------------

def test_open_uploads_one_constant_effect_at_zero_and_plays_it(fake_evdev):
    with LinuxFFDevice("/dev/input/event7", effect_ms=1000) as device:
        dev = _opened(device)
        assert dev.calls == [
            ("upload", {"type": FF_CONSTANT, "id": -1, "direction": 0x0000, "trigger": (0, 0),
                        "replay": (1000, 0), "level": 0, "envelope": (0, 0, 0, 0)}),
            ("write", EV_FF, 0, 1)]


def test_render_updates_the_same_effect_with_clipped_levels(fake_evdev):
    forces = [1.0, -3.0, 10.0, -0.25, -0.25, 0.0]
    with LinuxFFDevice("/dev/input/event7") as device:
        for f in forces:
            device.render(f, 2.0)
        dev = _opened(device)
        uploads = dev.uploads()
    # 0.5 of full scale, -1.5 clipped, 5 clipped, -0.125; the repeated force is not sent again
    expected = [0, round(0.5 * 0x7FFF), -0x7FFF, 0x7FFF, round(-0.125 * 0x7FFF), 0]
    assert [u["level"] for u in uploads] == expected
    assert [u["id"] for u in uploads] == [-1] + [0] * (len(expected) - 1)  # updated, never re-created
    assert len(dev.effects) == 0  # erased on close
    assert [c for c in dev.calls if c[0] == "write"] == [("write", EV_FF, 0, 1), ("write", EV_FF, 0, 0)]


class Clock:
    """The station's clock, moved by hand (s)."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_the_effect_is_sent_again_every_refresh_period_of_the_station_clock(fake_evdev):
    clock = Clock()
    with LinuxFFDevice("/dev/input/event7", max_force_N=2.0, clock=clock) as device:
        dev = _opened(device)
        start = len(dev.calls)
        for t in (5.0, 9.99):  # an unchanged force before the refresh is due: nothing
            clock.t = 100.0 + t
            device.render(0.0, 8.0)
        assert len(dev.calls) == start
        clock.t = 110.0  # 10 s after the open: upload and play again, at the level of the moment
        device.render(1.0, 8.0)
        assert dev.calls[start:] == [("upload", {**dev.uploads()[0], "id": 0, "level": round(0x7FFF / 2)}),
                                     ("write", EV_FF, 0, 1)]
        clock.t = 115.0
        device.axes()
        device.render(1.0, 8.0)
        assert len(dev.calls) == start + 2
        clock.t = 120.5  # due again: the station's next axes() sends it, without a state
        device.axes()
        assert dev.calls[start + 2:] == [("upload", {**dev.uploads()[0], "id": 0, "level": round(0x7FFF / 2)}),
                                         ("write", EV_FF, 0, 1)]
        assert device.refreshes == 2


def test_a_65_s_drive_replays_the_effect_at_most_10_s_apart(fake_evdev):
    """50 commands and 25 states a second, a force that changes now and then: the effect is played
    at the open and then every 10 s (within a command's 20 ms), whatever the level does."""
    clock = Clock()
    play = ("write", EV_FF, 0, 1)
    with LinuxFFDevice("/dev/input/event7", clock=clock) as device:
        dev = _opened(device)
        plays = [clock.t] * dev.calls.count(play)
        for i in range(1, 65 * 50 + 1):
            clock.t = 100.0 + i / 50
            before = dev.calls.count(play)
            device.axes()
            if i % 2 == 0:
                device.render(1.0 if (i // 1000) % 2 else -0.5, 2.0)
            plays += [clock.t] * (dev.calls.count(play) - before)
        levels = {u["level"] for u in dev.uploads()}
    assert plays == [100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0] and device.refreshes == 6
    assert levels == {0, round(-0.25 * 0x7FFF), round(0.5 * 0x7FFF)}
    never = LinuxFFDevice("/dev/input/event7", refresh_s=None, clock=clock)
    with never:
        clock.t += 1000.0
        never.axes()
        never.render(0.5, 2.0)
        assert OPENED[-1].calls.count(play) == 1 and never.refreshes == 0
    with pytest.raises(ValueError, match="--ff-refresh"):
        LinuxFFDevice("/dev/input/event7", refresh_s=0.0)


def test_sign_direction_and_inversion(fake_evdev):
    """f > 0 (toward +v) is a positive level in the stick's direction 0x0000; --invert-force flips it."""
    with LinuxFFDevice("/dev/input/event7") as stick:
        stick.render(-1.0, 2.0)
        up = _opened(stick).uploads()[-1]
    assert up["direction"] == 0x0000 and up["level"] < 0
    FAKE_DEVICES["/dev/input/event8"] = _stick()
    with LinuxFFDevice("/dev/input/event8", direction=DIRECTION_WHEEL, invert_force=True) as wheel:
        wheel.render(-1.0, 2.0)
        up = _opened(wheel).uploads()[-1]
    assert up["direction"] == 0x4000 and up["level"] == -ff_level(-1.0, 2.0) > 0


def test_close_stops_then_erases_then_closes_even_after_an_error(fake_evdev):
    device = LinuxFFDevice("/dev/input/event7")
    with pytest.raises(RuntimeError):
        with device:
            device.render(0.7, 1.0)
            raise RuntimeError("the station failed")
    dev = _opened(device)
    assert dev.calls[-3:] == [("write", EV_FF, 0, 0), ("erase", 0), ("close",)]
    device.close()  # twice: nothing more
    assert dev.calls[-1] == ("close",) and dev.calls.count(("close",)) == 1
    with pytest.raises(DeviceError, match="/dev/input/event7 is not open"):
        device.render(0.1, 1.0)


def test_axes_from_absinfo(fake_evdev):
    FAKE_DEVICES["/dev/input/event7"]["abs"][ABS_Y][0] = -16384  # stick half forward
    FAKE_DEVICES["/dev/input/event7"]["abs"][ABS_X][0] = 32767  # full right
    with LinuxFFDevice("/dev/input/event7") as device:
        v, omega = device.axes()
        assert v == pytest.approx((16384 - 0.5 - 128) / (32767.5 - 128))
        assert omega == -1.0  # right is a clockwise turn
        FAKE_DEVICES["/dev/input/event7"]["abs"][ABS_Y][0] = 100  # within flat
        assert device.axes()[0] == 0.0


def test_wheel_axes_by_name(fake_evdev):
    FAKE_DEVICES["/dev/input/event7"]["abs"][ABS_RZ] = [255, 0, 255, 0, 0, 0]
    with LinuxFFDevice("/dev/input/event7", v_axis="ABS_RZ", omega_axis="ABS_X") as device:
        assert device.axes() == (1.0, 0.0)  # ABS_X at 0 is within its flat


def test_missing_evdev_names_the_device_and_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "evdev", None)  # import evdev -> ImportError
    with pytest.raises(DeviceError) as err:
        LinuxFFDevice("/dev/input/event3").open()
    message = str(err.value)
    assert "/dev/input/event3" in message and "evdev" in message
    assert "pip install 'lvca-cosim[devices]'" in message


@pytest.mark.parametrize("ff_codes, has", [([FF_RUMBLE, FF_GAIN], "FF_RUMBLE, FF_GAIN"), ([], "none")])
def test_device_without_constant_force(fake_evdev, ff_codes, has):
    FAKE_DEVICES["/dev/input/event4"] = _stick(ff=ff_codes, name="Rumble Pad")
    with pytest.raises(DeviceError) as err:
        LinuxFFDevice("/dev/input/event4").open()
    message = str(err.value)
    assert "/dev/input/event4 (Rumble Pad)" in message and "FF_CONSTANT" in message
    assert f"capabilities: {has}." in message and "--device null" in message
    assert OPENED[-1].closed and OPENED[-1].calls == [("close",)]  # nothing uploaded, fd released


def test_missing_axis_and_bad_axis_name(fake_evdev):
    with pytest.raises(DeviceError, match=r"/dev/input/event7 \(Fake stick\) has no axis ABS_RZ; "
                                          r"its axes: ABS_X, ABS_Y\. Choose others"):
        LinuxFFDevice("/dev/input/event7", v_axis="-ABS_RZ").open()
    with pytest.raises(DeviceError, match="'ABS_QQ' is not an absolute axis"):
        LinuxFFDevice("/dev/input/event7", omega_axis="ABS_QQ").open()
    assert all(d.closed for d in OPENED)


def test_no_device_no_permission_read_only(fake_evdev):
    with pytest.raises(DeviceError, match=r"/dev/input/event9: no such input device.*by-id"):
        LinuxFFDevice("/dev/input/event9").open()
    FAKE_DEVICES["/dev/input/event5"] = _stick(denied=True)
    with pytest.raises(DeviceError, match=r"/dev/input/event5: no permission to open .*'input'"):
        LinuxFFDevice("/dev/input/event5").open()
    for refusal in ["write", "upload"]:  # a read-only file fails at the first write or the upload
        FAKE_DEVICES["/dev/input/event6"] = _stick(read_only=refusal)
        with pytest.raises(DeviceError, match=r"/dev/input/event6: no permission to write to"):
            LinuxFFDevice("/dev/input/event6").open()
        assert OPENED[-1].closed


def test_null_device():
    with NullDevice((0.5, -1.0)) as device:
        assert device.axes() == (0.5, -1.0)
        device.render(-3.0, 2.0)
        assert device.last_fraction == -1.0 and device.renders == 1
    with pytest.raises(ValueError, match="-1..1"):
        NullDevice((1.5, 0.0))


# -- the station ---------------------------------------------------------------------

LIMITS = {"v_max": 0.4, "omega_max": 1.2, "f_max": 2.0}


def _serve(handler):
    """A websockets server on 127.0.0.1 in a thread; returns (server, url)."""
    from websockets.sync.server import serve

    server = serve(handler, "127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, "http://127.0.0.1:%d/" % server.socket.getsockname()[1]


def _state(k, stamp, force):
    you = {"robot": "r2", "v_ref": 0.0, "omega_ref": 0.0, "v_new": 0.0, "omega_new": 0.0,
           "force": force, "status": "driving", "clamped": 0, "ack": None}
    return json.dumps({"type": "state", "k": k, "t": 0.01 * k, "stamp": stamp, "status": "running",
                       "robots": [], "you": you})


def test_station_sends_scaled_commands_and_renders_the_forces(fake_evdev):
    axes = FAKE_DEVICES["/dev/input/event7"]["abs"]
    axes[ABS_Y][:] = [-32768, -32768, 32767, 0, 0, 0]  # full forward
    axes[ABS_X][:] = [-16384, -32768, 32767, 0, 0, 0]  # half left
    forces = [0.5, -1.0, 3.0, -0.2]
    seen, paths, sent = [], [], []

    def handler(ws):
        paths.append(ws.request.path)
        ws.send(json.dumps({"type": "welcome", "protocol": "lvca-live/2", "robot": "r2", "info": {},
                            "state_rate": 50.0, "dead_man": 0.5, "limits": LIMITS, "status": "running"}))
        for k, force in enumerate(forces):
            stamp = 10.0 + k
            ws.send(_state(k, stamp, force))
            sent.append(stamp)
            while True:  # until the station answers this state
                command = json.loads(ws.recv(timeout=5))
                seen.append((command, list(sent)))
                if command.get("echo") == stamp:
                    break
            if k == 1:
                axes[ABS_Y][0] = 32767  # pull the stick fully back
        ws.send(json.dumps({"type": "ended", "reason": "t_end", "folder": "runs/x"}))

    device = LinuxFFDevice("/dev/input/event7", max_force_N=4.0)  # a device of 4 N; the robot's limit is 2 N
    server, url = _serve(handler)
    try:
        report = station.run(url + "?token=a%2Fb&protocol=lvca-live/1", "r2", device)
    finally:
        server.shutdown()
    assert paths == ["/operator/r2?token=a%2Fb&protocol=lvca-live%2F2"]  # the station's own version wins
    assert (report.ended, report.folder, report.states, report.done) == ("t_end", "runs/x", 4, False)
    assert report.commands >= len(seen) >= 4

    commands = [c for c, _ in seen]
    import jsonschema
    from orchestrator.live.protocol import SCHEMAS  # the server's contract (docs/live-protocol.md)
    for command in commands:
        jsonschema.validate(command, SCHEMAS["command"])
    assert [c["seq"] for c in commands] == list(range(len(commands)))
    assert all(set(c) <= {"v_ref", "omega_ref", "seq", "t", "echo"} for c in commands)
    assert all(math.isfinite(c["t"]) for c in commands)
    assert [c["t"] for c in commands] == sorted(c["t"] for c in commands)
    for command, sent_before in seen:
        assert command.get("echo", sent_before[0]) in sent_before  # an echo of a state received
    assert [c["echo"] for c in commands if "echo" in c] == [10.0, 11.0, 12.0, 13.0]  # once each
    omega_expected = (16384 - 0.5) / 32767.5 * LIMITS["omega_max"]
    assert all(c["omega_ref"] == pytest.approx(omega_expected) for c in commands)
    # full forward until the answer to the second state, full back from the answer to the third
    answer_2 = next(i for i, c in enumerate(commands) if c.get("echo") == 11.0)
    answer_3 = next(i for i, c in enumerate(commands) if c.get("echo") == 12.0)
    assert all(c["v_ref"] == pytest.approx(0.4) for c in commands[:answer_2 + 1])
    assert all(c["v_ref"] == pytest.approx(-0.4) for c in commands[answer_3:])

    dev = _opened(device)
    levels = [u["level"] for u in dev.uploads()]
    assert levels == [0] + [ff_level(f, 4.0, limit_N=LIMITS["f_max"]) for f in forces]
    # in newtons on the 4 N device: 0.5 N, -1 N, 3 N clipped to the robot's 2 N, -0.2 N
    assert levels[1:] == [round(0.125 * 0x7FFF), round(-0.25 * 0x7FFF), round(0.5 * 0x7FFF),
                          round(-0.05 * 0x7FFF)]
    assert dev.calls[-3:] == [("write", EV_FF, 0, 0), ("erase", 0), ("close",)]


def test_station_done_after_duration_and_refused_robot():
    got = []

    def handler(ws):
        if ws.request.path.split("?")[0] == "/operator/r9":
            ws.send(json.dumps({"type": "error", "field": "robot", "value": "r9",
                                "message": "robot 'r9' is taken by another station: choose a free one"}))
            ws.close(1008)
            return
        ws.send(json.dumps({"type": "welcome", "limits": LIMITS}))
        while True:
            msg = json.loads(ws.recv(timeout=5))
            got.append(msg)
            if msg.get("type") == "done":
                return

    server, url = _serve(handler)
    try:
        report = station.run(url.replace("http", "ws"), "r1", NullDevice((0.25, 0.0)), duration=0.1)
        with pytest.raises(station.StationError, match="refused: robot 'r9' is taken") as err:
            station.run(url, "r9", NullDevice())
    finally:
        server.shutdown()
    assert err.value.status == 2
    assert report.done and report.ended is None and got[-1] == {"type": "done"}
    assert got[:-1] and all(c["v_ref"] == pytest.approx(0.1) and c["omega_ref"] == 0.0 for c in got[:-1])
    assert "echo" not in got[0]  # no state received: nothing to echo


def test_station_fails_when_the_device_is_unplugged(fake_evdev):
    def handler(ws):
        ws.send(json.dumps({"type": "welcome", "limits": LIMITS}))
        FAKE_DEVICES["/dev/input/event7"]["unplugged"] = True
        ws.wait_closed()  # the station closes the connection instead of sending a command

    device = LinuxFFDevice("/dev/input/event7")
    server, url = _serve(handler)
    try:
        with pytest.raises(station.StationError, match=r"/dev/input/event7 stopped answering.*unplugged") as err:
            station.run(url, "r1", device)
    finally:
        server.shutdown()
    assert err.value.status == 1
    dev = _opened(device)
    assert dev.calls[-3:] == [("write", EV_FF, 0, 0), ("erase", 0), ("close",)]  # force stopped


def test_operator_url():
    v2 = "protocol=lvca-live%2F2"
    assert station.operator_url("http://10.0.0.2:8765/", "r1") == f"ws://10.0.0.2:8765/operator/r1?{v2}"
    assert station.operator_url("wss://h:1/x?token=T", "r3") == f"wss://h:1/operator/r3?token=T&{v2}"
    with pytest.raises(station.StationError, match="'ftp://h' is not a server address"):
        station.operator_url("ftp://h", "r1")


def test_cli_errors_exit_2():
    cmd = [sys.executable, "-m", "orchestrator.live.devices.station"]
    proc = subprocess.run(cmd + ["ws://127.0.0.1:9", "r1", "--device", "/dev/input/event99"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    # without evdev: install it; with it: no such device. Both name the device
    assert "station: /dev/input/event99: " in proc.stderr and proc.stdout == ""
    assert station.main(["localhost:1", "r1", "--device", "null"]) == 2
    assert station.main(["ws://127.0.0.1:9", "r1", "--device", "null", "--rate", "0"]) == 2
    assert station.main(["ws://127.0.0.1:9", "r1", "--device", "null", "--duration", "-1"]) == 2
    assert station.main(["ws://127.0.0.1:9", "r1", "--device", "null", "--max-force", "0"]) == 2
    assert station.main(["ws://127.0.0.1:9", "r1", "--device", "/dev/input/event99", "--ff-refresh", "-1"]) == 2
