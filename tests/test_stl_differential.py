"""Differential test: our parser and the numpy engine against rtamt.

Random formulas (comparisons of arithmetic over signals and literals;
not/and/or/implies/iff/xor; bounded and unbounded always/eventually/until;
once/historically/since; prev; and, in their own test, / sqrt exp pow next
rise fall), nested up to depth 4, judged on random traces at several
sampling periods by both backends.  Every robustness sample must agree
within 1e-9, and our parser's tree of every formula must be rtamt's.

rtamt is optional (the extra ``rtamt``; its antlr4 runtime does not import on
Python 3.13+): the tests that need it are skipped there, with the reason.
The numpy-only tests (``bounded()`` keeps the verdicts) run everywhere.

The rtamt backend is handed ``iff``/``xor`` spelled out by the sound
definitions (``stl.rtamt_text``), so the comparison is with rtamt's min/max
over the same tree, not with rtamt's own ``-|a - b|`` (docs/properties.md).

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
from pytest_cpsprop.errors import PropertyError

needs_rtamt = pytest.mark.skipif(not stl.rtamt_available(),
                                 reason=f"rtamt does not import here: {stl.rtamt_problem()}")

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
def arithmetic(draw, depth: int = 2, extended: bool = False) -> str:
    if depth == 0 or draw(st.integers(0, 2)) == 0:
        if draw(st.booleans()):
            return draw(st.sampled_from(SIGNALS))
        return _literal(draw(st.one_of(st.sampled_from(LITERALS),
                                       st.floats(-5, 5, allow_nan=False, width=32))))
    ops = ["+", "-", "*", "abs"] + (["/", "sqrt", "exp", "pow"] if extended else [])
    op = draw(st.sampled_from(ops))
    a, b = draw(arithmetic(depth - 1, extended)), draw(arithmetic(depth - 1, extended))
    if op == "abs":
        return f"abs({a})"
    # the extended operators in shapes where both are defined (rtamt raises
    # from Python's math elsewhere, we raise a PropertyError)
    if op == "/":
        return f"({a} / (abs({b}) + 0.5))"
    if op == "sqrt":
        return f"sqrt(abs({a}))"
    if op == "exp":
        return f"exp(({a} / (abs({a}) + 1.0)))"
    if op == "pow":
        return f"pow((abs({a}) + 0.5), {draw(st.sampled_from(['2.0', '0.5', '(-1.0)', '3.0']))})"
    return f"({a} {op} {b})"


@st.composite
def atom(draw, extended: bool = False) -> str:
    op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!=="]))
    return f"({draw(arithmetic(extended=extended))} {op} {draw(arithmetic(extended=extended))})"


@st.composite
def interval(draw, period: Fraction, step: int) -> str:
    lo = draw(st.integers(0, 4)) * step
    hi = lo + draw(st.integers(0, 12)) * step  # often past the end of a short trace
    return f"[{_seconds_text(lo, period)}:{_seconds_text(hi, period)}]"


UNARY = ["not", "always", "eventually", "once", "historically", "prev"]
BINARY = ["and", "or", "implies", "iff", "xor", "until", "since"]
#: the operators rtamt evaluated alone before the numpy engine had them
UNARY_EXTENDED = ["next", "rise", "fall"]


@st.composite
def formula(draw, period: Fraction, step: int, depth: int, top: bool = True,
            extended: bool = False) -> str:
    if depth == 0 or (not top and draw(st.integers(0, 4)) == 0):
        return draw(atom(extended))
    if draw(st.booleans()):
        op = draw(st.sampled_from(UNARY + (UNARY_EXTENDED if extended else [])))
        arg = draw(formula(period, step, depth - 1, False, extended))
        if op in ("not", "prev", "next", "rise", "fall"):
            return f"{op}({arg})"
        bounds = draw(interval(period, step)) if draw(st.booleans()) else ""
        return f"{op}{bounds}({arg})"
    op = draw(st.sampled_from(BINARY))
    left = draw(formula(period, step, depth - 1, False, extended))
    right = draw(formula(period, step, depth - 1, False, extended))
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
def case(draw, max_len: int = 30, extended: bool = False):
    period, step = draw(st.sampled_from(PERIODS))
    text = draw(formula(period, step, depth=4, extended=extended))
    # Hypothesis favours small integers; mirror half of the draws so long
    # traces (windows cut by the end) are as common as short ones (and 1).
    k = draw(st.integers(0, max_len - 1))
    n = max_len - k if draw(st.booleans()) else k + 1
    trace = {name: draw(signal(n)) for name in SIGNALS}
    return text, period, trace


def _judge_both(text: str, period: Fraction, trace: dict, rtol: float = 0.0) -> None:
    prop = stl.parse(text)
    # our parser reads the formula as rtamt does
    assert stl.rtamt_tree(text, prop.identifiers) == prop.root, text
    fast = prop.compile(float(period), backend="numpy").robustness(trace)
    reference = prop.compile(float(period), backend="rtamt").robustness(trace)
    assert fast.shape == (len(trace["x"]),)
    assert not np.isnan(fast).any()
    np.testing.assert_allclose(fast, reference, atol=1e-9, rtol=rtol,
                               err_msg=f"{text} at period {period}")


@needs_rtamt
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


@needs_rtamt
@sizes(quick=30, exhaustive=300)
def test_numpy_matches_rtamt_on_every_operator(max_examples):
    """/ sqrt exp pow next rise fall too (math's and numpy's exp, sqrt and
    pow may differ in the last bit, hence a relative tolerance)."""
    @settings(max_examples=max_examples, **SETTINGS)
    @given(case(extended=True))
    def check(example):
        _judge_both(*example, rtol=1e-12)

    check()


@needs_rtamt
@sizes(quick=40, exhaustive=150)
def test_numpy_matches_rtamt_on_long_traces(max_examples):
    @settings(max_examples=max_examples, **SETTINGS)
    @given(long_case())
    def check(example):
        _judge_both(*example)

    check()


@needs_rtamt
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


@sizes(quick=40, exhaustive=500)
def test_bounded_copy_keeps_the_verdicts_of_the_original(max_examples):
    """``Property.bounded(D)``'s promise, on every Python: on a trace no
    longer than D, the same robustness at every sample (no NaN can make
    min/max depend on argument order any more)."""
    @settings(max_examples=max_examples, **SETTINGS)
    @given(case(extended=True), st.integers(0, 12))
    def check(example, extra):
        text, period, trace = example
        n = len(trace["x"])
        samples = (n - 1 + extra) * (3 if period == Fraction(1, 48) else 1)
        prop = stl.parse(text)
        try:
            original = prop.compile(float(period), backend="numpy").robustness(trace)
        except PropertyError:
            return  # e.g. inf - inf in arithmetic on robustness: refused alike below
        closed = prop.bounded(samples * period)
        bounded = closed.compile(float(period), backend="numpy").robustness(trace)
        np.testing.assert_array_equal(bounded, original, err_msg=f"{text} -> {closed.text}")

    check()


@sizes(quick=40, exhaustive=200)
def test_printed_text_parses_to_the_same_tree(max_examples):
    @settings(max_examples=max_examples, **SETTINGS)
    @given(case(extended=True))
    def check(example):
        prop = stl.parse(example[0])
        assert stl.parse(prop.to_text()).root == prop.root
        if stl.rtamt_available():  # and rtamt reads the printed text alike
            assert stl.rtamt_tree(prop.to_text(), prop.identifiers) == prop.root

    check()
