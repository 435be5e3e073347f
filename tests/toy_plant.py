"""A toy cyber-physical system with a planted bug, for the plugin's own tests.

A tank (the plant) is filled by a level controller; an alarm watches the
level. The controller has a planted unit bug: above a setpoint of 8 it scales
its command by 1.5, so the level settles above the rim (10) for setpoints
above about 9 with a low gain. The property ``always(level < rim)`` is
violated exactly there.

The tank has a reduced stand-in (the same first-order model stepped at the
controller's rate), so the slice of a level property drops the alarm and
takes the stand-in. ``WrongTank`` is a deliberately unfaithful stand-in (it
forgets the outflow), used to provoke surrogate mismatches.
"""

from __future__ import annotations

import math

from pytest_cpsprop import Choice, Component, Float, Space, System

OUTFLOW = 0.5   # 1/s: the tank drains in proportion to its level


class Tank(Component):
    name = "tank"
    reads = ("inflow",)
    writes = ("level",)
    params = ("level0",)
    rate = 100.0
    state = ("level",)
    feedthrough = False

    def reset(self, config):
        self.level = float(config["level0"])
        return {"level": self.level}

    def step(self, t, bus):
        self.level += (bus["inflow"] - OUTFLOW * self.level) / self.rate
        return {"level": self.level}


class ReducedTank(Tank):
    """The same dynamics, stepped at the controller's rate (exactly discretized)."""

    name = "reduced_tank"
    rate = 20.0

    def step(self, t, bus):
        decay = math.exp(-OUTFLOW / self.rate)
        u = bus["inflow"]
        self.level = self.level * decay + (u / OUTFLOW) * (1.0 - decay)
        return {"level": self.level}


class WrongTank(ReducedTank):
    """An unfaithful stand-in: it forgets the outflow, so it overfills."""

    name = "wrong_tank"

    def step(self, t, bus):
        self.level += bus["inflow"] / self.rate
        return {"level": self.level}


class OptimisticTank(ReducedTank):
    """An unfaithful stand-in that drains twice as fast as the real tank: it
    hides overfilling, where the surrogate is satisfied and the full model not."""

    name = "optimistic_tank"

    def step(self, t, bus):
        self.level += (bus["inflow"] - 1.0 * self.level) / self.rate
        return {"level": self.level}


class Controller(Component):
    name = "controller"
    reads = ("level",)
    writes = ("inflow",)
    params = ("setpoint", "gain", "patched")
    rate = 20.0
    state = ()

    def reset(self, config):
        self.setpoint = float(config["setpoint"])
        self.gain = float(config["gain"])
        self.patched = bool(config["patched"])
        return {"inflow": 0.0}

    def step(self, t, bus):
        # Feed-forward holds the setpoint against the outflow; P term corrects.
        u = self.gain * (self.setpoint - bus["level"]) + OUTFLOW * self.setpoint
        if not self.patched and self.setpoint > 8.0:
            u *= 1.5  # the planted bug: a unit conversion applied twice
        return {"inflow": min(max(u, 0.0), 20.0)}


class Alarm(Component):
    name = "alarm"
    reads = ("level",)
    writes = ("alarm",)
    params = ("alarm_level",)
    rate = 10.0

    def reset(self, config):
        self.threshold = float(config["alarm_level"])
        return {"alarm": 0.0}

    def step(self, t, bus):
        return {"alarm": 1.0 if bus["level"] > self.threshold else 0.0}


def space(patched: bool | None = None) -> Space:
    return Space([
        Float("level0", 0.0, 5.0, default=0.0),
        Float("setpoint", 0.0, 9.5, default=5.0),
        Float("gain", 0.1, 2.0, default=1.0),
        Float("alarm_level", 5.0, 12.0, default=9.0),
        Choice("patched", (False, True) if patched is None else (patched,)),
    ])


def tank_system(*, patched: bool | None = False, stand_in: type | None = ReducedTank,
                duration: float = 20.0, tank: type = Tank,
                controller: type = Controller) -> System:
    """The toy system; ``tank`` and ``controller`` swap in variants (faulty
    full models, crashing controllers) for the fault tests."""
    stand_ins = {"tank": stand_in()} if stand_in is not None else {}
    return System([tank(), controller(), Alarm()], space(patched), duration=duration,
                  stand_ins=stand_ins, sample_rate=10.0, name="tank")
