"""Runs that do not leak into each other, and writes checked on every tick.

Two user mistakes that used to give a wrong verdict without a word: run state
set in ``__init__`` instead of ``reset()`` (a patched controller reported as a
confirmed bug), and a stand-in that writes a misspelt signal after its first
cycle (a pass while the full model violates).
"""

from __future__ import annotations

import textwrap

import pytest

from pytest_cpsprop import Component, Float, Space, System, simulate
from pytest_cpsprop.errors import SimulationError

#: a monitor whose step counter lives in __init__: in fresh runs it never
#: reaches the alarm, carried over from run to run it does
COUNTER = textwrap.dedent('''
    import pytest
    from pytest_cpsprop import Component, Float, Space, System

    class Level(Component):
        name = "level_sensor"; writes = ("level",); params = ("level0",); rate = 20.0
        feedthrough = False
        def reset(self, config):
            return {"level": float(config["level0"])}
        def step(self, t, bus):
            return None

    class Watchdog(Component):
        name = "watchdog"; reads = ("level",); writes = ("alarm",); rate = 20.0
        def __init__(self):
            self.steps = 0          # the mistake: run state set here, not in reset()
        def reset(self, config):
            return {"alarm": 0.0}
        def step(self, t, bus):
            self.steps += 1
            return {"alarm": 1.0 if self.steps > 1000 else 0.0}

    class SharedWatchdog(Watchdog):
        """Worse: a run counter in a class attribute, out of the restore's reach;
        every third run raises a false alarm."""
        runs = 0
        def reset(self, config):
            type(self).runs += 1
            self.false_alarm = type(self).runs % 3 == 0
            return {"alarm": 0.0}
        def step(self, t, bus):
            return {"alarm": 1.0 if self.false_alarm and t > 5.0 else 0.0}

    def system(watchdog):
        return System([Level(), watchdog], Space([Float("level0", 0.0, 1.0)]),
                      duration=10.0, name="watchdog")

    @pytest.fixture
    def counting():
        return system(Watchdog())

    @pytest.fixture
    def sharing():
        return system(SharedWatchdog())
''')


def test_run_state_set_in_init_does_not_leak_into_the_next_run(pytester):
    """Each run starts from the components as they were built: 200 steps a
    run never reach the alarm, however many runs the search makes."""
    pytester.makeconftest(COUNTER)
    pytester.makepyfile(test_w=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(alarm < 0.5)", system="counting", max_examples=30)
        def test_watchdog_stays_quiet(cps_result):
            assert cps_result.examples == 30
            assert cps_result.surrogate.verdict == "satisfied"
    '''))
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def test_state_out_of_reach_is_a_named_error_never_a_confirmed_bug(pytester):
    """A class attribute survives the restore: the run is not repeatable,
    and the test errors saying so (Hypothesis notices first, replaying the
    violation) instead of confirming a bug that is not the model's."""
    pytester.makeconftest(COUNTER)
    pytester.makepyfile(test_w=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(alarm < 0.5)", system="sharing", max_examples=30)
        def test_watchdog_stays_quiet():
            pass
    '''))
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines([
        "*cpsprop: CpsError: the surrogate is not deterministic*keep run state in reset(), "
        "not in class attributes, globals or files*"])
    result.stdout.no_fnmatch_line("*full*confirmed*")   # no full verdict at all


class Sensor(Component):
    name = "sensor"
    writes = ("level",)
    rate = 10.0

    def reset(self, config):
        return {"level": 1.0}

    def step(self, t, bus):
        return {"levl": 2.0} if t >= 3.0 else {"level": 1.0}   # a misspelt key, late


def test_an_undeclared_write_after_the_first_cycle_is_an_error():
    system = System([Sensor()], Space([Float("k", 0.0, 1.0)]), duration=5.0)
    with pytest.raises(SimulationError, match=r"'sensor' returned \['levl'\], which it does "
                                              r"not declare in writes \['level'\] "
                                              r"\(at t=3\.0000 s\)") as info:
        simulate(system, {})
    assert info.value.component == "sensor"
    assert info.value.time == pytest.approx(3.0)
    assert info.value.config == {"k": 0.0}


def test_a_stand_in_with_a_late_misspelt_write_errors_instead_of_passing(toy):
    """The stand-in stops writing 'level' after 2 s (it writes 'levl'): the
    surrogate would hold a stale level and pass; the test errors instead."""
    toy.makepyfile(test_late=textwrap.dedent('''
        import pytest
        from toy_plant import tank_system, ReducedTank

        class Misspelt(ReducedTank):
            def step(self, t, bus):
                out = super().step(t, bus)
                return {"levl": out["level"]} if t >= 2.0 else out

        @pytest.fixture
        def misspelt():
            return tank_system(patched=False, stand_in=Misspelt)

        @pytest.mark.stl("always(level < 10.0)", system="misspelt", max_examples=10)
        def test_tank_never_overflows():
            pass
    '''))
    result = toy.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(errors=1)
    result.stdout.re_match_lines([
        r".*component 'reduced_tank' returned \['levl'\], which it does not declare in "
        r"writes \['level'\] \(at t=2\.0000 s\)"])


class Flip(Component):
    """Alternates between runs through a class attribute."""

    name = "flip"
    writes = ("x",)
    rate = 10.0
    flips = 0

    def reset(self, config):
        type(self).flips += 1
        self.value = float(type(self).flips % 2)
        return {"x": 0.0}

    def step(self, t, bus):
        return {"x": self.value}


def test_a_run_that_is_not_repeatable_is_named():
    from pytest_cpsprop import prepare

    harness = prepare(System([Flip()], Space([Float("k", 0.0, 1.0)]), duration=2.0),
                      "always(x < 2)")
    with pytest.raises(SimulationError, match=r"the surrogate run of this configuration is "
                                              r"not repeatable: 'x' \(written by 'flip'\) is "
                                              r"(1\.0|0\.0) in one run and (0\.0|1\.0) in the "
                                              r"next, at t=0\.1000 s; a run must depend only "
                                              r"on its configuration") as info:
        harness.check_repeatable({"k": 0.5}, "surrogate")
    assert info.value.config == {"k": 0.5}


def test_a_repeatable_run_passes_the_check():
    from pytest_cpsprop import prepare

    harness = prepare(System([Sensor()], Space([Float("k", 0.0, 1.0)]), duration=2.0),
                      "always(level < 2)")
    harness.check_repeatable({"k": 0.5}, "surrogate")   # no error
