"""Emergency controller: parachute release on critical battery.

The rule it must hold: while the vehicle is airborne, a critical battery
releases the parachute, unconditionally, within a bounded delay (ArduPlane's
BATT_FS_CRT_ACT = Parachute calls the release directly and skips the
altitude check). "Airborne" is powered flight (TAKE_OFF, GOTO or LAND) above
AIRBORNE_ALT: like ArduCopter, it refuses a release on the ground.

Two code paths of the same class, selected by the ``patched`` parameter:

* flawed (``patched`` false): the critical-battery release is gated by the
  deployment band ``min_deploy_alt <= altitude <= max_deploy_alt``. Outside
  it the controller keeps waiting (status BLOCKED) -- the bug pattern of the
  seed paper: at 20 m with a 60-80 m band, the parachute never comes out.
* patched (``patched`` true): the critical-battery path releases at once,
  whatever the altitude.

A release cuts the motors (``motor_cut``) and commands the parachute
(``chute_cmd``); both latch. The release mechanism itself, with its delay,
is ``parachute.ParachuteRelease``. This component runs unchanged in the full
model and in the surrogate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pytest_cpsprop.skipping import Discrete, probe

from . import constants as K

NOMINAL = "NOMINAL"
BLOCKED = "BLOCKED"
RELEASED = "RELEASED"


class EmergencyController(Discrete):
    """Critical-battery parachute release, flawed or patched."""

    name = "emergency"
    reads = ("battery", "altitude", "mode")
    writes = ("chute_cmd", "motor_cut", "band_margin")
    params = ("battery_critical", "min_deploy_alt", "max_deploy_alt", "patched")
    rate = K.CONTROL_RATE
    state = ("released",)
    #: the signed distance of the altitude to the deployment band when the
    #: flawed path decides (positive inside): the decision robustness cannot see
    guards = ("band_margin",)

    def __init__(self) -> None:
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.critical = float(config["battery_critical"])
        self.band = (float(config["min_deploy_alt"]), float(config["max_deploy_alt"]))
        self.patched = bool(config["patched"])
        self.released = False
        self.status = NOMINAL
        self.blocked_at: float | None = None    # first time a release was withheld
        self.released_at: float | None = None
        self._out["chute_cmd"] = self._out["motor_cut"] = 0.0
        self._out["band_margin"] = math.inf   # no decision taken yet
        return self._out

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float] | None:
        # the battery test first: it is what is false on nearly every step
        if self.released or bus["battery"] > self.critical:
            return None
        altitude = bus["altitude"]
        airborne = altitude > K.AIRBORNE_ALT and bus["mode"] in K.POWERED_FLIGHT_MODES
        if not airborne:
            return None
        if self.patched:
            return self._release(t)   # no altitude decision on this path: no margin
        margin = min(altitude - self.band[0], self.band[1] - altitude)
        if margin >= 0:
            self._out["band_margin"] = margin
            return self._release(t)
        # the flaw: an altitude gate on the critical-battery path
        self.status = BLOCKED
        if self.blocked_at is None:
            self.blocked_at = t
            return {"band_margin": margin}
        return None

    def quiet(self, t: Any, inputs: Mapping[str, Any]) -> int:
        """Steps before ``step`` acts. Before the battery is first critical,
        ``step`` returns at its first test whatever the altitude or the mode,
        and once released it latches; from a critical sample on, the answer
        is :meth:`step`'s own, run on a copy (``probe``), so the altitude gate
        under test is never written a second time.
        """
        if self.released:
            return len(t)
        critical = np.flatnonzero(~(inputs["battery"] > self.critical))
        start = int(critical[0]) if len(critical) else len(t)
        if start == len(t):
            return start
        return start + probe(self, t[start:], {s: a[start:] for s, a in inputs.items()})

    def _release(self, t: float) -> Mapping[str, float]:
        self.released = True
        self.released_at = t
        self.status = RELEASED
        self._out["chute_cmd"] = self._out["motor_cut"] = 1.0
        return self._out
