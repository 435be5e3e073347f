"""The scheduler's loop does what its docstring says, tick for tick.

``pytest_cpsprop.system.run`` precomputes one hyper-period of the schedule
and runs the rest in chunks between wall-clock checks, with a fast path when
every component runs at the sampling rate. These tests hold it to the plain
definition: on every base tick, in execution order, each component whose
period divides the tick steps; the bus is sampled after the ticks whose
number plus one divides by the sampling stride.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from pytest_cpsprop import Component
from pytest_cpsprop.component import execution_order
from pytest_cpsprop.errors import SimulationError, SimulationTimeout
from pytest_cpsprop.schedule import Schedule


def run(components, config, *, seconds, sample_rate, fidelity, timeout=None):
    return Schedule(components, sample_rate).run(config, seconds=seconds, fidelity=fidelity,
                                                 timeout=timeout)


class Logged(Component):
    """Writes a function of its inputs, its step count and the time; logs each call."""

    def __init__(self, name, reads, writes, rate, feedthrough=True, quiet_every=0):
        self.name, self.reads, self.writes, self.rate = name, reads, writes, rate
        self.feedthrough = feedthrough
        self.quiet_every = quiet_every  # return None on every n-th step
        self.calls = []

    def reset(self, config):
        self.n = 0
        self.calls = []
        return {w: float(config["k"]) for w in self.writes}

    def step(self, t, bus):
        inputs = tuple(bus[r] for r in self.reads)
        self.calls.append((t, inputs))
        self.n += 1
        if self.quiet_every and self.n % self.quiet_every == 0:
            return None
        value = sum(inputs) * 0.5 + self.n + 10.0 * t
        return {w: value + i for i, w in enumerate(self.writes)}


def components(rates):
    fast, mid, slow = rates
    return [
        Logged("plant", ("u",), ("x",), fast, feedthrough=False),
        Logged("sensor", ("x",), ("y",), mid, quiet_every=3),
        Logged("ctrl", ("y", "x"), ("u", "v"), slow),
    ]


def reference(comps, config, seconds, sample_rate):
    """The definition, written plainly."""
    ordered = execution_order(comps)
    base = max([c.rate for c in ordered] + [sample_rate])
    strides = [round(base / c.rate) for c in ordered]
    record_stride = round(base / sample_rate)
    n_ticks = math.ceil(seconds * base - 1e-9)
    names = sorted({s for c in ordered for s in c.writes})
    bus = dict.fromkeys(names, 0.0)
    for c in ordered:
        bus.update(c.reset(dict(config)) or {})
    rows = [[bus[s] for s in names]]
    for tick in range(n_ticks):
        t = tick / base
        for c, k in zip(ordered, strides, strict=True):
            if tick % k == 0:
                out = c.step(t, bus)
                if out:
                    bus.update(out)
        if (tick + 1) % record_stride == 0:
            rows.append([bus[s] for s in names])
    return {s: np.array([r[i] for r in rows]) for i, s in enumerate(names)}


CASES = {
    # one rate: the fast path
    "one_rate": ((48.0, 48.0, 48.0), 48.0, 3.3),
    # three rates and a sampling stride of 4: a hyper-period of 60 ticks
    "multi_rate": ((60.0, 20.0, 12.0), 15.0, 2.71),
    # shorter than one hyper-period
    "short": ((60.0, 20.0, 12.0), 15.0, 0.4),
    # sampling faster than the slow components, longer than a few chunks
    "sample_fast": ((240.0, 48.0, 16.0), 240.0, 5.02),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_run_matches_the_plain_definition(case):
    rates, sample_rate, seconds = CASES[case]
    config = {"k": 0.25}
    expected_comps, actual_comps = components(rates), components(rates)
    expected = reference(expected_comps, config, seconds, sample_rate)
    trace = run(actual_comps, config, seconds=seconds, sample_rate=sample_rate,
                fidelity="full")
    assert set(trace.signals) == set(expected)
    for name, values in expected.items():
        assert np.array_equal(trace.signals[name], values), name
    for e, a in zip(expected_comps, actual_comps, strict=True):
        assert a.calls == e.calls, a.name
    assert len(trace) == len(expected["x"]) > 1


class Sleepy(Component):
    name = "sleepy"
    writes = ("x",)

    def __init__(self, rate):
        self.rate = rate

    def reset(self, config):
        return {"x": 0.0}

    def step(self, t, bus):
        time.sleep(0.002)
        return {"x": t}


@pytest.mark.parametrize("rates", [(50.0,), (50.0, 10.0)], ids=["one_rate", "multi_rate"])
def test_a_slow_run_is_stopped_by_its_timeout(rates):
    comps = [Sleepy(rates[0])]
    if len(rates) > 1:
        comps.append(Logged("slow", ("x",), ("y",), rates[1]))
    with pytest.raises(SimulationTimeout, match=r"exceeded 0\.05 s of wall time"):
        run(comps, {"k": 0.0}, seconds=100.0, sample_rate=rates[-1], fidelity="full",
            timeout=0.05)


class Leaky(Component):
    name = "leaky"
    writes = ("x",)

    def reset(self, config):
        return {"x": 0.0}

    def step(self, t, bus):
        return None

    def close(self):
        raise OSError("handle already closed")


def test_a_failing_close_is_an_error_naming_the_component():
    with pytest.raises(SimulationError, match=r"'leaky' raised OSError in close\(\)"):
        run([Leaky()], {}, seconds=1.0, sample_rate=48.0, fidelity="full")


def test_a_failing_close_does_not_hide_the_run_s_own_error():
    class Broken(Leaky):
        def step(self, t, bus):
            raise ValueError("sensor unplugged")

    with pytest.raises(SimulationError, match="raised ValueError: sensor unplugged"):
        run([Broken()], {}, seconds=1.0, sample_rate=48.0, fidelity="full")
