"""Telemetry and geofence: distance from home and a fence-breach flag.

Reads the position and reports the horizontal distance from home and whether
the vehicle is outside the geofence (a cylinder of ``fence_radius`` around
home, ``fence_alt`` high). Nothing in the flight stack reacts to it here, so
a parachute property's slice drops it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from pytest_cpsprop.system import Component

from . import constants as K
from .flight import HOME


class Telemetry(Component):
    """Distance from home and geofence breach, at the telemetry rate."""

    name = "telemetry"
    reads = ("x", "y", "altitude")
    writes = ("distance_home", "geofence_breach")
    params = ("fence_radius", "fence_alt")
    rate = K.TELEMETRY_RATE

    def __init__(self) -> None:
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.radius = float(config["fence_radius"])
        self.ceiling = float(config["fence_alt"])
        self._out["distance_home"] = 0.0
        self._out["geofence_breach"] = 0.0
        return self._out

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float]:
        d = math.hypot(bus["x"] - HOME[0], bus["y"] - HOME[1])
        out = self._out
        out["distance_home"] = d
        out["geofence_breach"] = 1.0 if d > self.radius or bus["altitude"] > self.ceiling \
            else 0.0
        return out
