"""No verdict is an artifact of the trace ending; undeclared writes are caught."""

import pytest

from pytest_cpsprop import Component, Float, Space, System, simulate
from pytest_cpsprop.errors import SimulationError
from pytest_cpsprop.oracle import Oracle
from pytest_cpsprop.stl import parse

DURATION = 10.0


class LateAnswer(Component):
    """Raises a request half a second before the mission ends; the answer comes
    one second later, after the mission but within the property's 2 s bound."""

    name = "late"
    writes = ("request", "answer")
    params = ("lag",)
    rate = 10.0

    def reset(self, config):
        self.lag = config["lag"]
        return {"request": 0.0, "answer": 0.0}

    def step(self, t, bus):
        return {"request": 1.0 if t >= DURATION - 0.5 else 0.0,
                "answer": 1.0 if t >= DURATION - 0.5 + self.lag else 0.0}


def system():
    return System([LateAnswer()], Space([Float("lag", 0.0, 5.0, default=1.0)]),
                  duration=DURATION, sample_rate=10.0)


SPEC = "always(request > 0.5 implies eventually[0:2](answer > 0.5))"


def test_the_run_covers_the_future_horizon_past_the_mission():
    s = system()
    assert s.run_length(SPEC) == pytest.approx(DURATION + 2.0 + 0.1)
    trace = simulate(s, {"lag": 1.0}, property=SPEC)
    assert len(trace) * trace.period >= DURATION + 2.0


def test_an_answer_after_the_mission_end_still_counts():
    s = system()
    prop = parse(SPEC).bounded(s.duration)
    oracle = Oracle(prop, s.period, ())
    assert not oracle.judge(simulate(s, {"lag": 1.0}, property=SPEC)).violated
    # ...and a late answer beyond the bound is a real violation.
    assert oracle.judge(simulate(s, {"lag": 3.0}, property=SPEC)).violated


def test_judging_only_the_mission_would_have_been_wrong():
    """The same trace cut at the mission end violates: the extension matters."""
    s = system()
    trace = simulate(s, {"lag": 1.0}, seconds=DURATION)
    assert Oracle(parse(SPEC), s.period, ()).judge(trace).violated


def test_a_step_that_writes_an_undeclared_signal_is_caught():
    class Sloppy(Component):
        name = "sloppy"
        writes = ("x",)

        def step(self, t, bus):
            return {"x": 1.0, "y": 2.0}

    s = System([Sloppy()], Space([Float("k", 0, 1)]), duration=1.0)
    with pytest.raises(SimulationError, match=r"returned \['y'\], which it does not declare"):
        simulate(s, {})
