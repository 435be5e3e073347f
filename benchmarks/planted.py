"""A planted narrow-band bug, for the search benchmark of ``benchmarks/run.py``.

A motor mount is driven by a rotor whose speed controller has a loop gain
``gain`` in [0, 10]. The mount has a structural resonance: when the gain lies
in a narrow band around ``CENTER`` (width ``WIDTH``, 0.5 % of the gain's
range) the vibration eats up the mount's clearance and the property

    always(clearance > 0)

is violated. Outside the band the clearance at its lowest point equals the
distance of the gain to the band, so the robustness of the property is

    rho(gain) = |gain - CENTER| - WIDTH / 2

a V with its tip in the band: a search steered by robustness has a gradient
towards the band from every point of the space. The other parameters
(``load``, ``ripple``, ``phase``, ``mode``) shape the clearance signal over
time but never its minimum, so the failure region is exactly the band:
``FAILURE_FRACTION`` of the space, whatever they are.

The band's centre is an arbitrary-looking number on purpose: a search that
favours round values or the ends of ranges cannot stumble on it. It is also
written as a ratio of integers, not as a float literal: Hypothesis draws
about 5 % of its floats from the float literals of the user's own modules
(``hypothesis.internal.constants_ast``), and a literal ``CENTER`` here would
hand the guided search the answer.
"""

from __future__ import annotations

import math

from pytest_cpsprop import Choice, Component, Float, Space, System

PROPERTY = "always(clearance > 0)"

GAIN_LOW, GAIN_HIGH = 0.0, 10.0
CENTER = 61734 / 10000   # centre of the resonance band (gain units); see above
WIDTH = 0.05             # width of the band: 0.5 % of [GAIN_LOW, GAIN_HIGH]
FAILURE_FRACTION = WIDTH / (GAIN_HIGH - GAIN_LOW)
DURATION = 2.0           # s
RATE = 10.0              # Hz


class Mount(Component):
    """Clearance of the motor mount over time; dips below 0 only in the band."""

    name = "mount"
    reads = ()
    writes = ("clearance",)
    params = ("gain", "load", "ripple", "phase")
    rate = RATE
    state = ("clearance",)
    feedthrough = False

    def reset(self, config):
        self.margin = abs(float(config["gain"]) - CENTER) - WIDTH / 2.0
        self.load = float(config["load"])
        self.ripple = float(config["ripple"])
        self.phase = float(config["phase"])
        return {"clearance": self._clearance(0.0)}

    def _clearance(self, t: float) -> float:
        # The ripple term is >= 0 and 0 at t = 0, so min over t is the margin.
        swing = 1.0 - math.cos(2.0 * math.pi * (1.0 + self.load) * t)
        return self.margin + self.ripple * swing * (1.0 + 0.5 * math.sin(self.phase))

    def step(self, t, bus):
        return {"clearance": self._clearance(t + 1.0 / self.rate)}


class Logger(Component):
    """Writes a status word; no influence on the clearance (the slice drops it)."""

    name = "logger"
    reads = ("clearance",)
    writes = ("status",)
    params = ("mode",)
    rate = RATE

    def step(self, t, bus):
        return {"status": 1.0 if bus["clearance"] > 0.5 else 0.0}


def space() -> Space:
    return Space([
        Float("gain", GAIN_LOW, GAIN_HIGH, default=1.0),
        Float("load", 0.0, 1.0, default=0.5),
        Float("ripple", 0.0, 0.5, default=0.1),
        Float("phase", 0.0, 6.28, default=0.0),
        Choice("mode", ("idle", "cruise", "sport"), default="cruise"),
    ])


def build_system() -> System:
    return System([Mount(), Logger()], space(), duration=DURATION, sample_rate=RATE,
                  name="planted_band",
                  description=f"resonance band of width {WIDTH} at gain {CENTER}")


def in_band(config) -> bool:
    """Ground truth: does ``config`` lie in the failure region?"""
    return abs(float(config["gain"]) - CENTER) < WIDTH / 2.0
