"""Example vehicle of pytest-cpsprop: a parachute-class quadrotor.

A multi-mode flight stack on a PyBullet airframe, with a critical-battery
parachute release in a flawed and a patched version. ``model.build_system``
builds the System; ``reduced`` holds the stand-ins the surrogate runs.
"""

from .constants import GOTO, IDLE, LAND, MODE_NAMES, PARACHUTE, TAKE_OFF

__all__ = ["IDLE", "TAKE_OFF", "GOTO", "LAND", "PARACHUTE", "MODE_NAMES", "build_system"]


def build_system(*args, **kwargs):
    """See :func:`drone.model.build_system` (imported on first use)."""
    from .model import build_system as build

    return build(*args, **kwargs)
