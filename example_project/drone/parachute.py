"""Parachute release mechanism and canopy.

After ``chute_cmd`` the release fires once ``chute_delay`` has passed (the
motors are already stopped; ArduPilot's CHUTE_DELAY_MS, 500 ms by default,
is the same pause between motor stop and release). From then on
``deployed`` is 1 (latched) and the canopy inflates over CANOPY_OPEN_TIME:
``canopy`` ramps linearly from 0 to 1 and scales the canopy drag in the
airframe (and in the reduced vertical model). This component runs unchanged
in the full model and in the surrogate.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pytest_cpsprop.skipping import Discrete

from . import constants as K

#: slack on the release time, for step times that are sums of floats
_TIME_TOL = 1e-9


class ParachuteRelease(Discrete):
    """Delayed, latched release and a linear canopy opening."""

    name = "parachute"
    reads = ("chute_cmd",)
    writes = ("deployed", "canopy")
    params = ("chute_delay",)
    rate = K.CONTROL_RATE
    state = ("deployed", "canopy")

    def __init__(self) -> None:
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.delay = float(config["chute_delay"])
        self.commanded_at: float | None = None
        self.deployed_at: float | None = None
        self._out["deployed"] = self._out["canopy"] = 0.0
        return self._out

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float] | None:
        if self.deployed_at is not None:
            if self._out["canopy"] >= 1.0:
                return None
            self._out["canopy"] = min(1.0, (t - self.deployed_at) / K.CANOPY_OPEN_TIME)
            return self._out
        if self.commanded_at is None:
            if bus["chute_cmd"] < 0.5:
                return None
            self.commanded_at = t
        if t - self.commanded_at >= self.delay - _TIME_TOL:
            self.deployed_at = t
            self._out["deployed"] = 1.0
            return self._out
        return None

    def quiet(self, t: Any, inputs: Mapping[str, Any]) -> int:
        """Steps before ``step`` would act: the command, the release, the canopy."""
        n = len(t)
        if self.deployed_at is not None:
            return n if self._out["canopy"] >= 1.0 else 0   # opening: every step counts
        if self.commanded_at is None:
            acts = ~(inputs["chute_cmd"] < 0.5)
        else:
            acts = t - self.commanded_at >= self.delay - _TIME_TOL
        hits = np.flatnonzero(acts)
        return int(hits[0]) if len(hits) else n

