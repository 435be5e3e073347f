"""Fixtures of the example project: the quadrotor System in its two versions.

This is what a user writes for a real vehicle: one fixture per System under
test. The System is described once (drone/model.py); the stl marker names the
fixture, and pytest-cpsprop does the slicing, the search and the escalation.
"""

import pytest

from drone.model import build_system


@pytest.fixture
def drone_flawed():
    """The flight stack with the emergency controller as shipped (altitude-gated)."""
    return build_system(patched=False)


@pytest.fixture
def drone_patched():
    """The same stack with the critical-battery path un-gated (the patch)."""
    return build_system(patched=True)
