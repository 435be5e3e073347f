"""The transference margin: a surrogate "satisfied" counts only past the
surrogate's own error, near misses go to the full model, and a test that
cannot tell says so."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pytest_cpsprop import decide
from pytest_cpsprop.escalation import FullRun
from pytest_cpsprop.harness import _decided_apart
from pytest_cpsprop.outcomes import FullVerdict
from pytest_cpsprop.results import Verdict
from pytest_cpsprop.transference import SAFETY, Margin, learn_pair

OPTIMISTIC = textwrap.dedent('''
    import pytest
    from toy_plant import OptimisticTank, tank_system

    @pytest.fixture
    def optimistic():
        return tank_system(patched=False, stand_in=OptimisticTank)
''')


def test_margin_is_unknown_until_a_pair_is_seen_then_twice_the_largest_error():
    m = Margin()
    assert math.isinf(m.delta) and "unknown" in m.describe()
    m.learn(0.5, 0.4)
    m.learn(1.0, 1.3)
    assert math.isinf(m.delta)    # two pairs say too little of the largest error
    m.learn(0.2, 0.25)
    m.learn(None, 1.0)            # a fault: nothing to learn
    m.learn(float("inf"), 1.0)    # not a number one can subtract
    assert m.pairs == 3
    assert m.max_error == pytest.approx(0.3)
    assert m.delta == pytest.approx(SAFETY * 0.3)
    assert Margin(fixed=0.01).delta == 0.01   # the user's δ wins


class GuardsSay:
    """A harness stand-in whose guard comparison is given: (errors, flipped)."""

    def __init__(self, errors, flipped):
        self.answer = (errors, set(flipped))

    def guard_errors(self, config, full):
        return self.answer

    def complete(self, config):
        return dict(config)


def full_run(robustness):
    verdict = FullVerdict.CONFIRMED if robustness < 0 else FullVerdict.SATISFIED
    return FullRun(Verdict(verdict, robustness=robustness), trace=object())


@pytest.mark.parametrize("surrogate, full, flipped, teaches_delta", [
    (0.001, -0.11, {"band"}, False),   # a boundary flip: the guard decided apart
    (0.0004, -0.0002, set(), True),    # verdicts differ, no guard flipped: continuous
    (0.05, 0.02, {"band"}, True),      # a guard flipped but the verdicts agree
    (-0.2, -0.1, set(), True),         # plain agreement
])
def test_delta_learns_every_pair_but_a_boundary_flip_which_the_guard_margin_learns(
        surrogate, full, flipped, teaches_delta):
    margin, guards = Margin(), {}
    learn_pair(GuardsSay({"band": 0.03}, flipped), margin, guards, {}, surrogate,
               full_run(full))
    assert margin.pairs == int(teaches_delta)
    assert margin.max_error == (pytest.approx(abs(surrogate - full)) if teaches_delta else 0.0)
    assert guards["band"].pairs == 1 and guards["band"].max_error == 0.03


def test_the_same_pair_judged_again_teaches_nothing_new():
    """A stored counterexample replayed and escalated on every run (or a seeded
    search's near misses, the same each run) is one pair, not one per run: it
    can neither satisfy MIN_PAIRS alone nor change the committed store."""
    margin, guards = Margin(), {}
    config = {"x": 0.25}
    for _ in range(3):
        learn_pair(GuardsSay({"band": 0.03}, set()), margin, guards, config, 0.01,
                   full_run(0.02))
    assert margin.pairs == 1 and guards["band"].pairs == 1
    assert math.isinf(margin.delta)          # one configuration is not three pairs
    again = Margin.from_dict(margin.to_dict())   # what the next run starts from
    again.learn(0.01, 0.02, config)
    assert again.pairs == 1 and again.to_dict() == margin.to_dict()
    again.learn(0.01, 0.05, {"x": 0.5})
    assert again.pairs == 2 and again.max_error == pytest.approx(0.04)


def test_a_guard_decided_apart_only_where_both_models_took_the_decision():
    inf = math.inf
    assert _decided_apart(np.array([inf, 0.002, 0.002]), np.array([inf, -0.001, -0.001]))
    assert _decided_apart(np.array([inf, 0.0]), np.array([inf, -1e-9]))     # 0 releases
    assert not _decided_apart(np.array([inf, 0.2]), np.array([inf, 0.1]))
    assert not _decided_apart(np.array([inf, inf]), np.array([inf, -0.1]))  # one never decided


def test_a_stored_margin_that_cannot_be_read_starts_afresh():
    assert Margin.from_dict({"pairs": 3, "max_error": 0.2}).delta == pytest.approx(0.4)
    assert math.isinf(Margin.from_dict({"pairs": 2, "max_error": 0.2}).delta)
    for bad in (None, [], {"pairs": "x"}, {"pairs": 1, "max_error": -1.0},
                {"pairs": 1, "max_error": float("nan")}):
        assert math.isinf(Margin.from_dict(bad).delta), bad


def optimistic_project(toy):
    """The toy tank with its optimistic stand-in, one test of the rim, a budget
    of ten near misses."""
    toy.makeconftest(toy.path.joinpath("conftest.py").read_text() + OPTIMISTIC)
    toy.makepyfile(test_near=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="optimistic", max_examples=40,
                         escalate_budget=10)
        def test_rim():
            pass
    '''))


def test_near_misses_of_an_optimistic_surrogate_reveal_the_missed_violation(toy):
    optimistic_project(toy)
    result = toy.runpytest("-p", "no:cacheprovider", "--cps-report=r.json")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines([
        "*missed violation: the full model violates the property where the surrogate is "
        "satisfied*",
        "*transference: margin δ* near miss* escalated (budget 10), * left within the "
        "margin*",
        "*counterexample (a near miss the full model violates*"])
    [test] = json.loads((toy.path / "r.json").read_text())["tests"]
    t = test["transference"]
    assert test["kind"] == "missed_violation" and t["missed"] is True
    assert 1 <= t["escalated"] <= 10 and t["pairs"] == t["escalated"]
    # the full verdict is the near miss's own full run: its time and when it failed
    assert test["full"]["seconds"] > 0 and test["full"]["first_violation_s"] is not None


def test_a_near_miss_left_unchecked_makes_the_test_undecided(toy):
    """With no budget and nothing known of the surrogate's error, the plugin
    cannot call the tank safe: undecided, not passed."""
    toy.makepyfile(test_und=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=20,
                         escalate_budget=0)
        def test_rim():
            pass
    '''))
    result = toy.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines([
        "*undecided: the surrogate satisfies the property, but not by more than its error*",
        "*transference: margin δ unknown (0 of the 3 pairs it needs judged on both "
        "models); 0 near misses escalated (budget 0), * left within the margin*"])


def test_the_learned_margin_is_kept_and_a_later_run_starts_from_it(toy):
    toy.makepyfile(test_keep=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=20)
        def test_rim(cps_result):
            assert cps_result.transference["undecided"] == 0
    '''))
    first = toy.runpytest("-p", "no:cacheprovider", "--cps-report=1.json")
    first.assert_outcomes(passed=1)
    second = toy.runpytest("-p", "no:cacheprovider", "--cps-report=2.json")
    second.assert_outcomes(passed=1)
    t1 = json.loads((toy.path / "1.json").read_text())["tests"][0]["transference"]
    t2 = json.loads((toy.path / "2.json").read_text())["tests"][0]["transference"]
    assert t1["pairs"] >= 1 and t1["delta"] is not None
    assert t2["pairs"] >= t1["pairs"]          # started from the stored pairs
    assert t2["max_error"] >= t1["max_error"]


def test_a_margin_given_on_the_marker_is_used_and_not_stored(toy):
    toy.makepyfile(test_fixed=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=20,
                         margin=0.0)
        def test_rim(cps_result):
            t = cps_result.transference
            assert t["fixed"] and t["delta"] == 0.0 and t["escalated"] == 0
    '''))
    toy.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=1)
    assert not list((toy.path / ".cpsprop" / "store").glob("*.yaml"))


def test_decide_audits_the_policy_one_configuration_at_a_time():
    from toy_plant import OptimisticTank, tank_system

    system = tank_system(patched=False, stand_in=OptimisticTank)
    config = {"level0": 5.0, "setpoint": 9.5, "gain": 2.0}   # overfills for real
    unknown = decide(system, "always(level < 10.0)", config)
    assert unknown.surrogate.verdict == "satisfied"
    assert unknown.escalated is not None and "near miss" in unknown.escalated
    assert unknown.full is not None and unknown.final == "violated"
    trusting = decide(system, "always(level < 10.0)", config, margin=0.0)
    assert trusting.final == "satisfied" and trusting.full is None
    assert trusting.escalated is None


GUARDED = textwrap.dedent('''
    import pytest
    from pytest_cpsprop import Component, Float, Space, System

    class Sensor(Component):
        """Reads 1 cm high: the stand-in below does not."""
        name = "sensor"; writes = ("x",); params = ("a",); rate = 10.0; feedthrough = False
        bias = 0.01
        def reset(self, config):
            return {"x": float(config["a"]) + self.bias}
        def step(self, t, bus):
            return None

    class IdealSensor(Sensor):
        name = "ideal_sensor"
        bias = 0.0

    class Switch(Component):
        """Switches on above 0.5; its decision's margin is a guard."""
        name = "switch"; reads = ("x",); writes = ("on", "switch_margin"); rate = 10.0
        guards = GUARDS
        def reset(self, config):
            return {"on": 0.0, "switch_margin": float("inf")}
        def step(self, t, bus):
            return {"on": float(bus["x"] > 0.5), "switch_margin": bus["x"] - 0.5}

    def build():
        return System([Sensor(), Switch()], Space([Float("a", 0.0, 0.5, default=0.1)]),
                      duration=2.0, stand_ins={"sensor": IdealSensor()}, name="switch")

    @pytest.fixture
    def switch():
        return build()
''')


@pytest.mark.parametrize("guards, outcome", [("()", "passed"),
                                             ("('switch_margin',)", "failed")],
                         ids=["no_guard_declared", "guard_declared"])
def test_a_decision_flip_robustness_cannot_see_is_caught_by_its_guard(pytester, guards,
                                                                       outcome):
    """The full sensor reads 1 cm high and switches on for a in (0.49, 0.5],
    where the surrogate stays off. The property's robustness is lowest far
    from the switch (at a = 0, from its second clause), so its near misses
    teach δ but never come near the flip: without a guard the test passes
    (the blind spot); with the guard declared, the runs that came closest to
    the switch are escalated, and the flip is a missed violation."""
    pytester.makeconftest(GUARDED.replace("GUARDS", guards))
    pytester.makepyfile(test_switch=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(on < 0.5 and x > -0.4)", system="switch",
                         max_examples=40, escalate_budget=6)
        def test_switch_stays_off():
            pass
    '''))
    result = pytester.runpytest("-p", "no:cacheprovider", "--cps-report=r.json")
    result.assert_outcomes(**{outcome: 1})
    [test] = json.loads((pytester.path / "r.json").read_text())["tests"]
    if outcome == "failed":
        assert test["kind"] == "missed_violation"
        assert test["counterexample"]["a"] > 0.49
        guard = test["transference"]["guards"]["switch_margin"]
        assert guard["max_error"] == pytest.approx(0.01)


def test_decide_escalates_a_run_that_came_near_a_guard(pytester):
    """decide() applies the guard margins too: far from the switch the
    surrogate's verdict stands, near it the full model decides."""
    pytester.makepyfile(guardsys=GUARDED.replace("GUARDS", "('switch_margin',)"))
    pytester.syspathinsert()
    import importlib

    system = importlib.import_module("guardsys").build()
    far = decide(system, "always(on < 0.5)", {"a": 0.1}, margin=0.0,
                 guard_margins={"switch_margin": 0.02})
    assert far.escalated is None and far.final == "satisfied"
    near = decide(system, "always(on < 0.5)", {"a": 0.495}, margin=0.0,
                  guard_margins={"switch_margin": 0.02})
    assert near.escalated is not None and "switch_margin" in near.escalated
    assert near.final == "violated"   # the full sensor reads 0.505: the switch is on


def test_the_adversarial_sample_straddles_the_surrogate_s_decision_boundary():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from toy_plant import tank_system

    from pytest_cpsprop import conformance, prepare  # conformance: the module

    harness = prepare(tank_system(patched=False), "always(level < 10.0)")
    inside = harness.complete({"setpoint": 5.0, "gain": 1.0, "level0": 1.0})
    outside = harness.complete({"setpoint": 9.5, "gain": 1.0, "level0": 1.0})
    assert not harness.judge(inside).violated and harness.judge(outside).violated
    picks = conformance.adversarial(harness, 6, near=[(1.0, inside)], violating=[outside])
    below, above = picks[0], picks[1]
    assert not harness.judge(below).violated and harness.judge(above).violated
    # a hair apart: 14 halvings of the setpoint's 4.5 span
    assert 0 < above["setpoint"] - below["setpoint"] < 4.5 / 2 ** 13
    assert inside in picks   # then the near misses themselves


def test_a_stored_missed_violation_is_replayed_on_the_full_model(toy):
    """The surrogate never saw it fail: replayed on the surrogate it would
    read 'fixed'. On the full model it still fails, and says so."""
    optimistic_project(toy)
    toy.runpytest("-p", "no:cacheprovider").assert_outcomes(failed=1)
    again = toy.runpytest("-p", "no:cacheprovider", "--cps-report=r.json")
    again.assert_outcomes(failed=1)
    again.stdout.fnmatch_lines(["*stored missed violation * still fails on the full model*",
                                "*replayed stored * of test_near.py::test_rim: still_failing*"])
    [test] = json.loads((toy.path / "r.json").read_text())["tests"]
    assert test["kind"] == "missed_violation" and test["examples"] == 0   # no new search
    # the full verdict is the replay's own full run: its time and when it failed
    assert test["full"]["seconds"] > 0 and test["full"]["first_violation_s"] is not None


def test_surrogate_judgements_carry_each_guard_s_closest_margin(pytester):
    """What the search targets, both sides of the switch apart."""
    pytester.makepyfile(guardsys2=GUARDED.replace("GUARDS", "('switch_margin',)"))
    pytester.syspathinsert()
    import importlib

    from pytest_cpsprop import prepare

    harness = prepare(importlib.import_module("guardsys2").build(), "always(on < 0.5)")
    assert harness.judge({"a": 0.3}).guards == {"switch_margin": pytest.approx(-0.2)}
    assert harness.judge({"a": 0.3}, "full").guards == {}   # the surrogate's only


def test_a_second_identical_run_leaves_the_committed_store_as_it_was(toy):
    """The replayed counterexample is escalated again, and teaches δ nothing
    new: the store file (entries and margins) is not rewritten."""
    toy.makepyfile(test_rim=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="tank", max_examples=100)
        def test_rim():
            pass
    '''))
    toy.runpytest("-p", "no:cacheprovider").assert_outcomes(failed=1)
    [path] = (toy.path / ".cpsprop" / "store").glob("*.yaml")
    first = path.read_bytes()
    assert b"transference" in first         # the escalation taught a margin
    toy.runpytest("-p", "no:cacheprovider").assert_outcomes(failed=1)
    assert path.read_bytes() == first


def test_the_summary_names_a_store_file_rewritten_for_learned_margins_alone(toy):
    # a passing test's escalations teach the margin: the file changes, so the
    # user must see it to commit it; a run that teaches nothing new is silent
    toy.makepyfile(test_margins=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=20)
        def test_rim():
            pass
    '''))
    first = toy.runpytest("-p", "no:cacheprovider", "-p", "no:randomly")
    first.assert_outcomes(passed=1)
    [path] = (toy.path / ".cpsprop" / "store").glob("*.yaml")
    assert f"store: {path.resolve()} (learned margins)" in first.outlines
    before = path.read_bytes()
    again = toy.runpytest("-p", "no:cacheprovider", "-p", "no:randomly")
    assert path.read_bytes() == before
    assert not [line for line in again.outlines if line.startswith("store:")]


def test_many_files_rewritten_for_margins_are_counted_in_one_line():
    from pytest_cpsprop.report import store_lines

    failing = "/s/t.py_a.yaml"
    written = [Path(failing), *(Path(f"/s/t.py_{i}.yaml") for i in range(5))]
    assert store_lines([failing], written) == [
        f"store: {failing}", "store: learned margins rewritten in 5 more files under /s"]
    assert store_lines([], written[:2]) == [f"store: {written[1]} (learned margins)",
                                            f"store: {written[0]} (learned margins)"]
