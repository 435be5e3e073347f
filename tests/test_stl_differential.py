"""Differential test: the numpy engine against rtamt, sample by sample.

Random formulas over the natively supported fragment (comparisons of
arithmetic over signals and literals; not/and/or/implies/iff/xor; bounded and
unbounded always/eventually/until; once/historically/since; prev), nested up
to depth 4, judged on random traces at several sampling periods by both
backends.  Every robustness sample must agree within 1e-9.

Shapes excluded from generation because rtamt cannot handle them (verified
against rtamt 0.4.10, see pytest_cpsprop/stl.py):
  * ``expr - literal`` without parentheses: rtamt's parser reports an
    ambiguity, so every generated compound is parenthesised;
  * bare signals as formulas directly under bounded always/eventually: rtamt
    extends the signal's own list in place, corrupting later reads of it; the
    generator only puts comparisons at the leaves of the logic.
Length-1 traces are included: rtamt's ``evaluate`` crashes on them, and the
rtamt backend runs rtamt's visitor directly instead (same semantics).

Each test runs twice: ``[quick]`` in the default run, on a few examples, and
``[exhaustive]`` (marker ``exhaustive``, ``pytest -m exhaustive``) on the full
count. Both draw from the same derandomized sequence (one inner test
function), so the quick examples are among the first of the exhaustive ones.
The sizes are parameters rather than Hypothesis settings profiles: a profile
is process-wide and would also change the searches of the plugin's own
in-process pytester runs.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pytest_cpsprop import stl

# Periods, with the step (in samples) at which bounds are drawn so that the
# bound is a decimal literal that is an exact multiple of the period
# (k/48 s has a finite decimal form only when 3 divides k).
PERIODS = [(Fraction(1), 1), (Fraction(1, 2), 1), (Fraction(1, 10), 1), (Fraction(1, 48), 3)]
SIGNALS = ("x", "y", "z")
LITERALS = (-2.0, -1.5, -0.5, 0.0, 0.25, 1.0, 3.0)

SETTINGS = {"deadline": None, "derandomize": True, "database": None,
            "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large]}


def sizes(quick: int, exhaustive: int):
    """Parametrize ``max_examples``: ``quick`` by default, ``exhaustive`` under
    the ``exhaustive`` marker."""
    return pytest.mark.parametrize("max_examples", [
        pytest.param(quick, id="quick"),
        pytest.param(exhaustive, id="exhaustive", marks=pytest.mark.exhaustive)])


def _seconds_text(samples: int, period: Fraction) -> str:
    return stl._decimal_text(samples * period)


def _literal(value: float) -> str:
    text = repr(float(value))
    return f"({text})" if text.startswith("-") else text


@st.composite
def arithmetic(draw, depth: int = 2) -> str:
    if depth == 0 or draw(st.integers(0, 2)) == 0:
        if draw(st.booleans()):
            return draw(st.sampled_from(SIGNALS))
        return _literal(draw(st.one_of(st.sampled_from(LITERALS),
                                       st.floats(-5, 5, allow_nan=False, width=32))))
    op = draw(st.sampled_from(["+", "-", "*", "abs"]))
    if op == "abs":
        return f"abs({draw(arithmetic(depth - 1))})"
    return f"({draw(arithmetic(depth - 1))} {op} {draw(arithmetic(depth - 1))})"


@st.composite
def atom(draw) -> str:
    op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!=="]))
    return f"({draw(arithmetic())} {op} {draw(arithmetic())})"


@st.composite
def interval(draw, period: Fraction, step: int) -> str:
    lo = draw(st.integers(0, 4)) * step
    hi = lo + draw(st.integers(0, 12)) * step  # often past the end of a short trace
    return f"[{_seconds_text(lo, period)}:{_seconds_text(hi, period)}]"


UNARY = ["not", "always", "eventually", "once", "historically", "prev"]
BINARY = ["and", "or", "implies", "iff", "xor", "until", "since"]


@st.composite
def formula(draw, period: Fraction, step: int, depth: int, top: bool = True) -> str:
    if depth == 0 or (not top and draw(st.integers(0, 4)) == 0):
        return draw(atom())
    if draw(st.booleans()):
        op = draw(st.sampled_from(UNARY))
        arg = draw(formula(period, step, depth - 1, False))
        if op in ("not", "prev"):
            return f"{op}({arg})"
        bounds = draw(interval(period, step)) if draw(st.booleans()) else ""
        return f"{op}{bounds}({arg})"
    op = draw(st.sampled_from(BINARY))
    left = draw(formula(period, step, depth - 1, False))
    right = draw(formula(period, step, depth - 1, False))
    bounds = ""
    if op in ("until", "since") and draw(st.booleans()):
        bounds = draw(interval(period, step))
    return f"({left} {op}{bounds} {right})"


@st.composite
def signal(draw, n: int) -> list[float]:
    kind = draw(st.integers(0, 3))
    if kind == 0:  # constant signal
        return [draw(st.sampled_from(LITERALS))] * n
    if kind == 1:  # few distinct values: ties in min/max
        return draw(st.lists(st.sampled_from(LITERALS), min_size=n, max_size=n))
    return draw(st.lists(st.floats(-10, 10, allow_nan=False), min_size=n, max_size=n))


@st.composite
def case(draw, max_len: int = 30):
    period, step = draw(st.sampled_from(PERIODS))
    text = draw(formula(period, step, depth=4))
    # Hypothesis favours small integers; mirror half of the draws so long
    # traces (windows cut by the end) are as common as short ones (and 1).
    k = draw(st.integers(0, max_len - 1))
    n = max_len - k if draw(st.booleans()) else k + 1
    trace = {name: draw(signal(n)) for name in SIGNALS}
    return text, period, trace


def _judge_both(text: str, period: Fraction, trace: dict) -> None:
    prop = stl.parse(text)
    fast = prop.compile(float(period), backend="numpy").robustness(trace)
    reference = prop.compile(float(period), backend="rtamt").robustness(trace)
    assert fast.shape == (len(trace["x"]),)
    np.testing.assert_allclose(fast, reference, atol=1e-9, rtol=0,
                               err_msg=f"{text} at period {period}")


@sizes(quick=75, exhaustive=1000)
def test_numpy_matches_rtamt(max_examples):
    @settings(max_examples=max_examples, **SETTINGS)
    @given(case())
    def check(example):
        _judge_both(*example)

    check()


@st.composite
def long_case(draw):
    """Traces of 50..400 samples, built from a drawn seed (Hypothesis would
    cut lists this long short); windows then span many blocks of the sliding
    algorithms."""
    period, step = draw(st.sampled_from(PERIODS))
    text = draw(formula(period, step, depth=4))
    n = draw(st.integers(50, 400))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    trace = {}
    for name in SIGNALS:
        kind = rng.integers(3)
        if kind == 0:
            trace[name] = [float(rng.choice(LITERALS))] * n
        elif kind == 1:
            trace[name] = rng.choice(LITERALS, size=n).tolist()
        else:
            trace[name] = (np.cumsum(rng.normal(0, 1, n)) / 3).tolist()
    return text, period, trace


@sizes(quick=40, exhaustive=150)
def test_numpy_matches_rtamt_on_long_traces(max_examples):
    @settings(max_examples=max_examples, **SETTINGS)
    @given(long_case())
    def check(example):
        _judge_both(*example)

    check()


@sizes(quick=40, exhaustive=150)
def test_bounded_copy_matches_rtamt(max_examples):
    @settings(max_examples=max_examples, **SETTINGS)
    @given(case(), st.integers(0, 40))
    def check(example, samples):
        text, period, trace = example
        if period == Fraction(1, 48):
            samples *= 3  # keep the bound a finite decimal
        prop = stl.parse(text).bounded(samples * period)
        assert prop.horizon() < float("inf")
        _judge_both(prop.text, period, trace)

    check()


@sizes(quick=40, exhaustive=200)
def test_printed_text_parses_to_the_same_tree(max_examples):
    @settings(max_examples=max_examples, **SETTINGS)
    @given(case())
    def check(example):
        prop = stl.parse(example[0])
        assert stl.parse(prop.to_text()).root == prop.root

    check()
