"""Robustness descent: narrow failure regions are reached by the robustness
gradient, and what it finds is simplified; flat robustness costs little."""

import random

import pytest
from hypothesis import given, settings

from pytest_cpsprop import Component, Float, Space, System, prepare
from pytest_cpsprop.descent import Budget, descend, numeric, simplify
from pytest_cpsprop.search import Search

CENTER, WIDTH = 7.3291, 0.02  # a band of 0.2 % of the gain's range


class Resonance(Component):
    name = "mount"
    writes = ("clearance",)
    params = ("gain", "load")
    rate = 10.0
    feedthrough = False

    def reset(self, config):
        self.margin = abs(config["gain"] - CENTER) - WIDTH / 2
        return {"clearance": self.margin + config["load"]}

    def step(self, t, bus):
        return {"clearance": self.margin}


def checker(tmp_path):
    system = System([Resonance()], Space([Float("gain", 0.0, 10.0, default=1.0),
                                          Float("load", 0.0, 1.0, default=0.5)]),
                    duration=1.0, sample_rate=10.0)
    return prepare(system, "always(clearance > 0)")


@pytest.mark.parametrize("seed", range(5))
def test_a_narrow_band_is_found_by_descent_within_a_few_dozen_examples(tmp_path, seed):
    ch = checker(tmp_path)
    search = Search(space=ch.system.space, free=ch.slice.params, evaluate=ch.judge,
                    seed=seed, max_examples=300)
    out = search.falsify()
    assert out.counterexample is not None
    assert abs(out.counterexample["gain"] - CENTER) < WIDTH / 2
    # Uniform sampling would need about 500 examples on average for this band.
    assert out.examples < 80
    # Simplified: the parameter that does not matter went back to its default.
    assert out.counterexample["load"] == 0.5


def test_flat_robustness_makes_descent_give_up_after_one_gradient(tmp_path):
    ch = checker(tmp_path)
    space = ch.system.space

    def flat(config):
        return ch.judge({**config, "gain": 1.0})

    budget = Budget(100)
    assert descend(space, ["load"], space.defaults(), flat(space.defaults()).robustness,
                   flat, budget) is None
    assert 100 - budget.left <= 1  # one finite difference, then it stops


def test_simplify_keeps_the_violation_and_rounds(tmp_path):
    ch = checker(tmp_path)
    space = ch.system.space
    config = {"gain": CENTER + 0.001234, "load": 0.8765}
    j = ch.judge(config)
    assert j.violated
    best, best_j = simplify(space, ("gain", "load"), config, j, ch.judge,
                            Budget(50))
    assert best_j.violated and best["load"] == 0.5
    assert len(repr(best["gain"])) <= len(repr(config["gain"]))


SPACE = Space([Float("a", 0, 10), Float("b", 2, 5), Float("c", 0, 3)], ["a <= b", "c <= a"])


@settings(max_examples=200, deadline=None)
@given(SPACE.strategy())
def test_repair_always_gives_a_valid_configuration(config):
    rng = random.Random(repr(config))
    moved = {k: v + rng.uniform(-20, 20) for k, v in config.items()}
    SPACE.check(SPACE.repair(moved))
    assert SPACE.repair(config) == config  # a valid configuration is left alone


def test_numeric_skips_choices_and_fixed_ranges():
    from pytest_cpsprop import Choice

    space = Space([Float("a", 0, 1), Float("z", 2, 2), Choice("m", ("x", "y"))])
    assert numeric(space, ("a", "z", "m")) == ["a"]
