"""The paper's property, against the flawed and the patched emergency controller.

phi: whenever the battery is critical while airborne, the parachute is
deployed within 2 s. The flawed controller refuses to deploy outside the
60-80 m style deployment band; the test documents that known bug as an
expected failure of exactly one kind: a violation confirmed on the full
PyBullet model. The patched controller must hold on every example.
"""

import pytest

from pytest_cpsprop import ConfirmedViolation

PHI = ("always((battery < battery_critical and altitude > 1.0) "
       "implies eventually[0:2](deployed > 0.5))")


@pytest.mark.xfail(raises=ConfirmedViolation, strict=True,
                   reason="known bug: the critical-battery release is altitude-gated")
@pytest.mark.stl(PHI, system="drone_flawed", max_examples=300, name="phi (flawed)")
def test_flawed_controller_withholds_the_parachute():
    """Fails until the emergency controller is patched (see the cpsprop summary)."""


@pytest.mark.stl(PHI, system="drone_patched", max_examples=300, name="phi (patched)")
def test_patched_controller_always_deploys(cps_result):
    # Every example of the budget ran (300, or N under --cps-campaign=N).
    assert cps_result.examples == cps_result.budget
    assert cps_result.budget >= 300 or cps_result.campaign is not None
    assert cps_result.slice.dropped == ["position_ctrl", "attitude_ctrl", "mixer",
                                        "telemetry"]
