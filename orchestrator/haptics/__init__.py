"""The haptic layer between the filter's cut and the operator's hand (docs/haptics.md).

:func:`device_for` names the device a robot's operator feels the force on; the block that
renders the force (saturation at the device's f_max, the time-domain passivity layer) is
:mod:`.block`.
"""
from __future__ import annotations

from ..scenario.haptic import DEVICES, FALCON, NO_DEVICE, Device, HapticConfig
from .layer import config_of

__all__ = ["DEVICES", "FALCON", "NO_DEVICE", "Device", "HapticConfig", "device_for", "haptic_for"]


def haptic_for(scenario, robot_name: str) -> HapticConfig:
    """The haptic settings of robot ``robot_name`` (the defaults, passivity "none" on the ideal
    device, when the scenario gives none); KeyError naming the robots for an unknown name."""
    for robot in scenario.robots:
        if robot.name == robot_name:
            return config_of(robot)
    raise KeyError(f"no robot {robot_name!r} in the scenario; its robots are {[r.name for r in scenario.robots]}")


def device_for(scenario, robot_name: str) -> Device:
    """The device robot ``robot_name``'s operator feels the force on: ``.f_max`` (N, math.inf for
    "none"), ``.rate`` (Hz), ``.workspace`` (m, +- handle travel), ``.stiffness`` (N/m) and
    ``.damping`` (N*s/m), None where the device does not say."""
    return haptic_for(scenario, robot_name).device
