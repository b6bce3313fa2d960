"""Force-feedback devices for operator stations (docs/devices.md).

- :mod:`.base`: the :class:`ForceDevice` interface, :class:`NullDevice`, :class:`DeviceError`;
- :mod:`.linux_ff`: :class:`LinuxFFDevice`, a joystick or wheel through the Linux evdev
  force-feedback API (the ``evdev`` package, the ``devices`` extra, imported on open);
- :mod:`.station`: a Python operator station that drives one robot of ``lvca live`` from
  such a device (``python -m orchestrator.live.devices.station URL ROBOT --device PATH``).
"""
from .base import DeviceError, ForceDevice, NullDevice, force_fraction
from .linux_ff import LinuxFFDevice, ff_level

__all__ = ["DeviceError", "ForceDevice", "NullDevice", "LinuxFFDevice", "force_fraction", "ff_level"]
