"""Unit tests of pytest_cpsprop.stl: parsing, the node tree, both backends."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from fractions import Fraction

import numpy as np
import pytest

from pytest_cpsprop import stl
from pytest_cpsprop.errors import PropertyError, TraceError

PARACHUTE = ("always((battery < low_battery and altitude > 1.0) "
             "implies eventually[0:2] (deployed > 0.5))")
#: rtamt is optional (the extra ``rtamt``); where it does not import, the
#: tests of the rtamt backend are skipped with the reason.
needs_rtamt = pytest.mark.skipif(not stl.rtamt_available(),
                                 reason=f"rtamt backend unavailable: {stl.rtamt_problem()}")
BACKENDS = ["numpy", pytest.param("rtamt", marks=needs_rtamt)]
#: the backends a test can loop over here
BACKEND_NAMES = ["numpy", "rtamt"] if stl.rtamt_available() else ["numpy"]


def descent(battery, deployed, altitude=(10.0, 8.0, 6.0, 4.0, 2.0)):
    n = len(battery)
    return {"battery": list(battery), "low_battery": [0.2] * n,
            "altitude": list(altitude), "deployed": list(deployed)}


# --------------------------------------------------------------------------
# The parachute property, by hand (period 1 s: eventually[0:2] sees k..k+2)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
class TestParachute:
    def robustness(self, trace, backend):
        return stl.parse(PARACHUTE).compile(1.0, backend).robustness(trace)

    def test_deployed_in_time_is_satisfied(self, backend):
        # low from k=2 on; deployed at k=3 is within 2 s of every trigger.
        # implies: k0 max(0.7, -0.5), k1 max(0.3, 0.5), k2.. max(-0.1, 0.5)
        rob = self.robustness(descent([0.9, 0.5, 0.1, 0.1, 0.1], [0, 0, 0, 1, 1]), backend)
        np.testing.assert_allclose(rob, [0.5] * 5, atol=1e-12)

    def test_deployed_too_late_is_violated(self, backend):
        # low from k=1; deployment only at k=4 is 3 s later: at k=1 the
        # implication is max(-(0.2-0.1), 0-0.5) = -0.1.
        rob = self.robustness(descent([0.9, 0.1, 0.1, 0.1, 0.1], [0, 0, 0, 0, 1]), backend)
        np.testing.assert_allclose(rob, [-0.1, -0.1, 0.5, 0.5, 0.5], atol=1e-12)
        assert rob[0] < 0

    def test_no_obligation_on_the_ground(self, backend):
        # altitude 0.5 <= 1.0: the premise is false by 0.5 everywhere.
        trace = descent([0.1] * 5, [0] * 5, altitude=[0.5] * 5)
        np.testing.assert_allclose(self.robustness(trace, backend), [0.5] * 5, atol=1e-12)

    def test_trigger_at_the_end_sees_a_truncated_window(self, backend):
        # rtamt semantics: the window [4, 6] is cut to [4]; no deployment
        # there, so the last sample violates.
        rob = self.robustness(descent([0.9, 0.9, 0.9, 0.9, 0.1], [0] * 5), backend)
        np.testing.assert_allclose(rob, [-0.1] * 5, atol=1e-12)


@needs_rtamt
def test_parachute_backends_agree_on_a_long_trace():
    rng = np.random.default_rng(1)
    n = 3000
    trace = {"battery": np.linspace(1, 0, n) + rng.normal(0, 0.02, n),
             "low_battery": np.full(n, 0.3), "altitude": np.linspace(50, 0, n),
             "deployed": (np.arange(n) > 2600).astype(float)}
    prop = stl.parse(PARACHUTE)
    fast = prop.compile(0.01, "numpy").robustness(trace)
    slow = prop.compile(0.01, "rtamt").robustness(trace)
    np.testing.assert_allclose(fast, slow, atol=1e-9, rtol=0)
    assert fast[0] < 0  # deployed far more than 2 s after the battery went low


# --------------------------------------------------------------------------
# The Property object
# --------------------------------------------------------------------------

def test_identifiers_are_sorted_unique_and_include_parameters():
    prop = stl.parse("(battery < low_battery) and (battery > 0) "
                     "and eventually(zeta >= low_battery)")
    assert prop.identifiers == ("battery", "low_battery", "zeta")


@pytest.mark.parametrize("text, horizon", [
    (PARACHUTE, math.inf),
    ("eventually[0:2](x > 0)", 2.0),
    ("always[0:10](eventually[0:2](x > 0) and historically[0:1](y < 3))", 12.0),
    ("once[0:5](x > 0) and historically(y > 0) and (x > 0) since (y > 0)", 0.0),
    ("(x > 0) until[1:3] (y > 0)", 3.0),
    ("(x > 0) until (y > 0)", math.inf),
    ("prev(eventually[0:1.5](x > 0))", 1.5),
    ("once[0:4](eventually[1:2](x > 0))", 2.0),
    ("eventually[0:500ms](x > 0)", 0.5),
    ("x > 0", 0.0),
])
def test_horizon(text, horizon):
    assert stl.parse(text).horizon() == horizon


def test_horizon_counts_next_as_one_sample_when_given_the_period():
    prop = stl.parse("next(eventually[0:1](x > 0))")
    assert prop.horizon() == 1.0
    assert prop.horizon(period=0.1) == pytest.approx(1.1)


def test_bounded_closes_every_unbounded_future_operator():
    prop = stl.parse(PARACHUTE)
    closed = prop.bounded(10)
    assert closed.text == ("always[0:10]((((battery < low_battery) and (altitude > 1.0)) "
                           "implies eventually[0:2]((deployed > 0.5))))")
    assert closed.horizon() == 12.0
    assert closed.identifiers == prop.identifiers
    # the text is rtamt syntax for the same tree
    assert stl.parse(closed.text).root == closed.root


def test_bounded_leaves_past_and_bounded_operators_alone():
    prop = stl.parse("((x > 0) until (y > 0)) and once(x > 1) and eventually[0:1](y > 2)")
    closed = prop.bounded(2.5)
    assert "until[0:2.5]" in closed.text
    assert "once((x > 1.0))" in closed.text
    assert "eventually[0:1]" in closed.text
    assert closed.horizon() == 2.5
    already = stl.parse("always[0:3](x > 0)")
    assert already.bounded(10) is already


@pytest.mark.parametrize("backend", BACKENDS)
def test_bounded_copy_keeps_the_verdicts_on_traces_no_longer_than_the_bound(backend):
    prop = stl.parse("always((x > 0) implies ((y > 0) until eventually(x < -1)))")
    rng = np.random.default_rng(3)
    trace = {"x": rng.normal(size=31), "y": rng.normal(size=31)}  # 3.0 s at 0.1 s
    original = prop.compile(0.1, backend).robustness(trace)
    for duration in (30 * 0.1, 3.5, 10):
        closed = prop.bounded(duration)
        assert closed.horizon() == 3 * float(closed.root.bounds.hi)
        np.testing.assert_array_equal(closed.compile(0.1, backend).robustness(trace), original)
    assert "[0:3]" in prop.bounded(30 * 0.1).text  # 2.9999999999999996 read as 3
    shorter = prop.bounded(1).compile(0.1, backend).robustness(trace)
    assert not np.array_equal(shorter, original)


def test_bounded_refuses_a_duration_without_decimal_form():
    with pytest.raises(PropertyError, match="finite decimal"):
        stl.parse("always(x > 0)").bounded(100 / 48)


def test_bounded_copy_evaluates_like_the_explicitly_bounded_text():
    trace = {"x": [1.0, 2.0, -1.0, 3.0, 0.5, -2.0]}
    closed = stl.parse("always(x > 0)").bounded(2)
    explicit = stl.parse("always[0:2](x > 0)")
    for backend in BACKEND_NAMES:
        np.testing.assert_allclose(closed.compile(1.0, backend).robustness(trace),
                                   explicit.compile(1.0, backend).robustness(trace))


def test_to_text_round_trips_and_is_parenthesised():
    prop = stl.parse("abs(x - y) > 1 and (x - (-1.5)) * 2 <= y or not prev(x == 3)")
    text = prop.to_text()
    assert stl.parse(text).root == prop.root
    assert "(-1.5)" in text


def test_equal_texts_give_equal_properties_and_as_property_caches():
    assert stl.parse("x > 1") == stl.parse("x > 1")
    prop = stl.parse("x > 2")
    assert stl.as_property(prop) is prop
    assert stl.as_property("eventually(q > 7)") is stl.as_property("eventually(q > 7)")


def test_always_body():
    body = stl.parse(PARACHUTE).always_body()
    assert body.text.startswith("(((battery < low_battery)")
    assert body.identifiers == ("altitude", "battery", "deployed", "low_battery")
    assert stl.parse("eventually(x > 0)").always_body() is None


# --------------------------------------------------------------------------
# Parse errors
# --------------------------------------------------------------------------

def test_syntax_error_shows_spec_position_caret_and_hint():
    spec = "always((x > 1) and )"
    with pytest.raises(PropertyError) as info:
        stl.parse(spec)
    message = str(info.value)
    assert "1:20" in message  # line:column, 1-based
    lines = message.splitlines()
    spec_line = next(i for i, line in enumerate(lines) if line.strip() == spec)
    caret = lines[spec_line + 1]
    assert caret.strip() == "^"
    assert caret.index("^") - lines[spec_line].index(spec) == spec.index(")", 15)
    assert "hint:" in message


def test_syntax_error_on_a_later_line():
    spec = "always(x > 0) and\n    eventually[0:1] (y >> 1)"
    with pytest.raises(PropertyError, match=r"at 2:\d+") as info:
        stl.parse(spec)
    assert "eventually[0:1] (y >> 1)" in str(info.value)


@pytest.mark.parametrize("spec, hint", [
    ("x != 1", "!=="),
    ("s > 1", "reserved word"),
    ("(x > 1) and F > 2", "reserved word"),
    ("(x > 1) foo", "operator"),
    ("x' > 1", "not part of rtamt"),
    ("x.speed > 1", "plain signal names"),
    ("x/y > 1", "spaces"),
    ("time > 3", "rename"),
    ("input float x; x > 1", "single STL formula"),
    ("always[0s:1](x > 0)", "both bounds a unit"),
    ("always[2:1](x > 0)", "lower <= upper"),
    ("always[0:T](x > 0)", "numeric literals"),
    ("(x > 0) unless (y > 0)", "unless"),
    ("x > 1e999", "finite"),
    ("always(x > 0", "missing"),
    ("x > 0 <=> y > 0", "<->"),
    ("always > 0", "reserved word"),
    ("true", "comparison"),
    ("s_prev(x > 0)", "prev"),
    ("always[0:1ps](x > 0)", "ms"),
])
def test_parse_errors_have_helpful_hints(spec, hint):
    with pytest.raises(PropertyError) as info:
        stl.parse(spec)
    assert spec in str(info.value)
    assert hint in str(info.value).split("hint:")[1]


def test_unknown_backend_and_bad_period_are_property_errors():
    prop = stl.parse("x > 0")
    with pytest.raises(PropertyError, match="backend"):
        prop.compile(1.0, backend="cuda")
    for period in (0, -1.0, math.inf, math.nan):
        with pytest.raises(PropertyError, match="period"):
            prop.compile(period)


# --------------------------------------------------------------------------
# Backend choice
# --------------------------------------------------------------------------

def test_what_rtamt_refused_as_ambiguous_now_parses_with_the_usual_precedence():
    # rtamt's parser calls a bare `x - 1 > 0` ambiguous; the hint that said so
    # is gone with it, and `=>`, the other form it refused, is implies.
    assert stl.parse("x - 1 > 0").root == stl.parse("(x - 1) > 0").root
    assert stl.parse("x > 0 => y > 0").root == stl.parse("x > 0 implies y > 0").root


@pytest.mark.parametrize("text, trace, expected", [
    ("x / 2 > 1", {"x": [4.0, 1.0]}, [1.0, -0.5]),
    ("sqrt(x) > 1", {"x": [9.0, 0.25]}, [2.0, -0.5]),
    ("exp(x) > 1", {"x": [0.0, 1.0]}, [0.0, math.e - 1]),
    ("pow(x, 2) > 1", {"x": [3.0, -0.5]}, [8.0, -0.75]),
    ("next(x > 0)", {"x": [1.0, -2.0, 3.0]}, [-2.0, 3.0, math.inf]),
    ("rise(x > 0)", {"x": [1.0, -2.0, 3.0, 4.0]}, [1.0, -2.0, 2.0, -3.0]),
    ("fall(x > 0)", {"x": [1.0, -2.0, 3.0, -4.0]}, [-1.0, 1.0, -3.0, 3.0]),
])
@pytest.mark.parametrize("backend", ["auto", *BACKENDS])
def test_every_operator_is_evaluated_by_numpy_and_as_rtamt_does(text, trace, expected,
                                                                 backend):
    evaluator = stl.parse(text).compile(1.0, backend)
    assert evaluator.backend == ("rtamt" if backend == "rtamt" else "numpy")
    np.testing.assert_allclose(evaluator.robustness(trace), expected, rtol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("text, trace, where", [
    ("x / y > 1", {"x": [1.0, 2.0], "y": [1.0, 0.0]}, "(x / y)"),
    ("sqrt(x) > 1", {"x": [1.0, -4.0]}, "sqrt(x)"),
])
def test_a_value_that_is_not_a_number_names_the_sub_formula(backend, text, trace, where):
    with pytest.raises((PropertyError, TraceError)) as info:
        stl.parse(text).compile(1.0, backend).robustness(trace)
    if backend == "numpy":  # rtamt raises from Python's math; its message is its own
        assert isinstance(info.value, PropertyError)
        assert f"`{where}`" in str(info.value) and "sample 1" in str(info.value)


def test_supported_fragment_uses_numpy_under_auto():
    evaluator = stl.parse(PARACHUTE).compile(0.1)
    assert (evaluator.backend, evaluator.reason, evaluator.period) == ("numpy", None, 0.1)


# --------------------------------------------------------------------------
# rtamt's semantics, as reproduced
# --------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("text, x, expected", [
    ("x < 1", [0.0, 3.0], [1.0, -2.0]),          # b - a; strict == non-strict
    ("x >= 1", [0.0, 3.0], [-1.0, 2.0]),
    ("x == 1", [0.0, 3.0], [-1.0, -2.0]),        # -|a - b|
    ("x !== 1", [0.0, 3.0], [1.0, 2.0]),         # |a - b|
    ("prev(x > 0)", [1.0, 2.0, 3.0], [math.inf, 1.0, 2.0]),
    ("eventually[1:2](x > 0)", [1.0, 2.0, 3.0, 4.0], [3.0, 4.0, 4.0, -math.inf]),
    ("always[1:2](x > 0)", [1.0, 2.0, 3.0, 4.0], [2.0, 3.0, 4.0, math.inf]),
    ("once[1:2](x > 0)", [1.0, 2.0, 3.0, 4.0], [-math.inf, 1.0, 2.0, 3.0]),
    ("historically[1:2](x > 0)", [1.0, 2.0, 3.0, 4.0], [math.inf, 1.0, 1.0, 2.0]),
    ("always(x > 0)", [3.0, 1.0, 2.0], [1.0, 1.0, 2.0]),
    ("eventually[0:9](x > 0)", [3.0, 1.0, 2.0], [3.0, 2.0, 2.0]),  # bound past the end
])
def test_operator_semantics(backend, text, x, expected):
    rob = stl.parse(text).compile(1.0, backend).robustness({"x": x})
    np.testing.assert_array_equal(rob, expected)


@pytest.mark.parametrize("backend", BACKENDS)
def test_until_and_since_definitions(backend):
    # p until[a:b] q at k: max over t in [k+a, k+b] of min(q[t], min p[k..t-1]);
    # p is not needed at t itself, nor at all when t = k.
    trace = {"p": [5.0, 4.0, -1.0, 2.0, 2.0], "q": [-3.0, -2.0, 1.0, -4.0, 6.0]}
    until = stl.parse("(p > 0) until[1:2] (q > 0)").compile(1.0, backend).robustness(trace)
    # k=0: t=1 -> min(-2, 5) = -2; t=2 -> min(1, 5, 4) = 1  => 1
    # k=1: t=2 -> min(1, 4) = 1; t=3 -> min(-4, 4, -1) = -4 => 1
    # k=2: t=3 -> min(-4, -1); t=4 -> min(6, -1, 2)  => -1
    # k=3: t=4 -> min(6, 2) = 2; k=4: no t left => -inf
    np.testing.assert_array_equal(until, [1.0, 1.0, -1.0, 2.0, -math.inf])
    since = stl.parse("(p > 0) since[0:1] (q > 0)").compile(1.0, backend).robustness(trace)
    # k: max over t in [k-1, k] of min(q[t], min p[t+1..k]); k=3: t=2 gives
    # min(1, p[3]=2) = 1, t=3 gives q[3] = -4
    np.testing.assert_array_equal(since, [-3.0, -2.0, 1.0, 1.0, 6.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_iff_and_xor_have_the_boolean_meaning_and_are_never_nan(backend):
    # rtamt's iff is -|a - b|: both hold (1 and 2) would be "violated" (-1),
    # and two empty windows (-inf, -inf) would be NaN. Ours is
    # (a implies b) and (b implies a), xor its negation.
    trace = {"x": [1.0, -2.0, 1.0], "y": [2.0, -1.0, -3.0]}
    iff = stl.parse("(x > 0) iff (y > 0)").compile(1.0, backend).robustness(trace)
    np.testing.assert_array_equal(iff, [1.0, 1.0, -1.0])
    xor = stl.parse("(x > 0) xor (y > 0)").compile(1.0, backend).robustness(trace)
    np.testing.assert_array_equal(xor, -iff)
    # At the last sample both windows are empty: -inf iff -inf holds (+inf).
    prop = stl.parse("(eventually[1:1](x > 0)) iff (eventually[1:1](y > 0))")
    rob = prop.compile(1.0, backend).robustness(trace)
    np.testing.assert_array_equal(rob, [1.0, -1.0, math.inf])
    prev = stl.parse("prev(x > 0) iff prev(y > 0)").compile(1.0, backend).robustness(trace)
    assert prev[0] == math.inf and not np.isnan(prev).any()


@pytest.mark.parametrize("backend", BACKENDS)
def test_arithmetic_on_infinite_robustness_is_an_error_naming_the_sub_formula(backend):
    # inf - inf has no value; rtamt gives NaN (and then min/max decide by
    # argument order), we refuse it, naming the sub-formula and the sample.
    prop = stl.parse("((prev(x > 0)) - (prev(x > 0))) > 0 and (x * x) > 1")
    with pytest.raises(PropertyError, match=r"`\(\(prev\(\(x > 0.0\)\)\) - prev") as info:
        prop.compile(1.0, backend).robustness({"x": [1e200, 2.0]})
    if backend == "numpy":
        assert "sample 0 (t = 0 s)" in str(info.value) and "inf, inf" in str(info.value)
    # overflow alone is inf, as in Python, and no numpy warning (-W error)
    rob = stl.parse("(x * x) > 1").compile(1.0, backend).robustness({"x": [1e200, 2.0]})
    np.testing.assert_array_equal(rob, [math.inf, 3.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_sample_trace(backend):
    # rtamt's own evaluate() raises UnboundLocalError on one sample.
    rob = stl.parse(PARACHUTE).compile(0.1, backend).robustness(
        {"battery": [0.1], "low_battery": [0.2], "altitude": [5.0], "deployed": [1.0]})
    np.testing.assert_allclose(rob, [0.5])


# --------------------------------------------------------------------------
# Time bounds and periods
# --------------------------------------------------------------------------

def test_bound_that_is_not_a_multiple_of_the_period_is_refused():
    prop = stl.parse("eventually[0:0.25](x > 0)")
    for backend in ("auto", "numpy", "rtamt"):
        with pytest.raises(PropertyError, match="not a multiple") as info:
            prop.compile(0.1, backend)
        assert "0.2 or 0.3" in str(info.value)
    assert prop.compile(0.05).backend == "numpy"  # 5 samples: fine


@needs_rtamt
def test_rtamt_itself_refuses_non_multiple_bounds():
    # The behaviour we replicate (rather than round): rtamt raises.
    stl._load_rtamt()  # imports antlr4 without its DeprecationWarning
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.spec = "eventually[0:0.25](x > 0)"
    spec.parse()
    spec.set_sampling_period(0.1, "s", 0.1)
    with pytest.raises(Exception, match="multiple of the sampling period"):
        spec.evaluate({"time": [0.0, 0.1, 0.2], "x": [1.0, 2.0, 3.0]})


@pytest.mark.parametrize("backend", BACKENDS)
def test_period_of_one_48th_is_exact(backend):
    # 0.0625 s = 3 samples at 1/48 s; rtamt given the float 1/48 would refuse
    # every non-zero bound, so both backends use the exact fraction.
    x = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    rob = stl.parse("eventually[0:0.0625](x > 0.5)").compile(1 / 48, backend).robustness({"x": x})
    np.testing.assert_array_equal(rob, [0.5, 0.5, 0.5, 0.5, -0.5, -0.5])
    with pytest.raises(PropertyError, match="not a multiple"):
        stl.parse("eventually[0:0.05](x > 0.5)").compile(1 / 48, backend)


def test_exact_period_reading():
    assert stl._exact_period(0.1) == Fraction(1, 10)
    assert stl._exact_period(1 / 48) == Fraction(1, 48)
    assert stl._exact_period(0.001) == Fraction(1, 1000)
    assert stl._exact_period(Fraction(1, 3)) == Fraction(1, 3)


def test_units_are_converted_to_seconds():
    prop = stl.parse("eventually[0:500ms](x > 0) and always[0us:2000000us](x > -1)")
    assert prop.horizon() == 2.0
    assert "eventually[0:0.5]" in prop.to_text() and "always[0:2]" in prop.to_text()
    trace = {"x": [-1.0, -1.0, -1.0, 2.0, -1.0, -1.0, -1.0, -1.0]}
    for backend in BACKEND_NAMES:
        rob = prop.compile(0.25, backend).robustness(trace)
        # eventually over 3 samples, always over 9 (cut at the end)
        np.testing.assert_array_equal(rob[:3], [-1.0, 0.0, 0.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_signal_at_two_periods_gives_consistent_verdicts(backend):
    # x steps up at t = 1.5 s; "within 1 s" holds from t = 0.5 s on, whatever
    # the period, because bounds are seconds, not samples.
    prop = stl.parse("eventually[0:1](x > 0.5)")

    def judge(period):
        t = np.arange(0, 4, period)
        rob = prop.compile(period, backend).robustness({"x": (t >= 1.5).astype(float)})
        return dict(zip(np.round(t, 6), rob, strict=True))

    coarse, fine = judge(0.1), judge(0.05)
    for time_s in (0.0, 0.4, 0.5, 0.6, 1.0, 2.0, 3.0):
        assert coarse[time_s] == fine[time_s], time_s
    assert coarse[0.4] < 0 < coarse[0.5]

    # and a smooth signal: robustness at common times agrees closely
    smooth = stl.parse("always[0:2](x > -0.5) and eventually[0:1](x > 0.9)")
    t_coarse, t_fine = np.arange(0, 8, 0.1), np.arange(0, 8, 0.05)
    coarse = smooth.compile(0.1, backend).robustness({"x": np.sin(t_coarse)})
    fine = smooth.compile(0.05, backend).robustness({"x": np.sin(t_fine)})
    np.testing.assert_allclose(coarse, fine[::2], atol=0.01)
    assert np.array_equal(coarse > 0, fine[::2] > 0)


# --------------------------------------------------------------------------
# Trace errors
# --------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
class TestTraceErrors:
    def evaluator(self, backend):
        return stl.parse(PARACHUTE).compile(0.5, backend)

    def good(self, n=4):
        return {"battery": [0.5] * n, "low_battery": [0.2] * n,
                "altitude": [3.0] * n, "deployed": [0.0] * n, "extra": [1.0] * n}

    def test_missing_signal_is_named_and_the_trace_listed(self, backend):
        trace = self.good()
        del trace["deployed"]
        with pytest.raises(TraceError, match="'deployed'") as info:
            self.evaluator(backend).robustness(trace)
        assert "'battery'" in str(info.value) and "'extra'" in str(info.value)

    @pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
    def test_non_finite_value_names_signal_sample_and_time(self, backend, bad):
        trace = self.good()
        trace["altitude"][3] = bad
        with pytest.raises(TraceError, match=r"'altitude'.*sample 3.*t = 1\.5 s"):
            self.evaluator(backend).robustness(trace)

    def test_length_mismatch_names_the_signals(self, backend):
        trace = self.good()
        trace["battery"] = [0.5] * 3
        with pytest.raises(TraceError, match=r"'battery' has 3.*'low_battery' has 4"):
            self.evaluator(backend).robustness(trace)

    def test_empty_trace(self, backend):
        with pytest.raises(TraceError, match="empty"):
            self.evaluator(backend).robustness({k: [] for k in self.good()})

    def test_extra_signals_are_ignored_and_arrays_accepted(self, backend):
        trace = {k: np.asarray(v) for k, v in self.good().items()}
        trace["extra"] = np.ones(99)  # not read by the property
        assert self.evaluator(backend).robustness(trace).shape == (4,)


# --------------------------------------------------------------------------
# Cost discipline
# --------------------------------------------------------------------------

@needs_rtamt
def test_rtamt_parses_each_property_at_most_once_and_only_when_used(monkeypatch):
    stl._load_rtamt()
    from rtamt.spec.abstract_specification import AbstractSpecification

    calls = []
    original = AbstractSpecification.parse
    monkeypatch.setattr(AbstractSpecification, "parse",
                        lambda self: (calls.append(self.spec), original(self))[1])
    text = "always((u < 0.125 and v > 1.0) implies eventually[0:2] (w > 0.5))"
    prop = stl.as_property(text)
    assert calls == []  # our parser; rtamt is not even needed
    rng = np.random.default_rng(0)
    evaluators = [prop.compile(p, b) for p in (0.5, 0.25) for b in ("numpy", "rtamt", "auto")]
    assert calls == []
    for _ in range(20):
        trace = {name: rng.normal(size=12) for name in ("u", "v", "w")}
        for evaluator in evaluators:
            evaluator.robustness(trace)
    assert stl.as_property(text) is prop
    assert calls == [stl.rtamt_text(prop.root)]  # once, the printed tree


def test_importing_the_module_and_parsing_do_not_import_numpy_or_rtamt():
    code = textwrap.dedent("""
        import sys
        import pytest_cpsprop.stl
        p = pytest_cpsprop.stl.parse("always((x > 0) iff eventually[0:1](y - x <= 4))")
        p.bounded(10).horizon()
        print(sorted(m for m in ("numpy", "rtamt", "antlr4") if m in sys.modules))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_oracle_first_violation_of_a_bounded_always_is_in_absolute_time():
    import numpy as np

    from pytest_cpsprop.oracle import Oracle
    from pytest_cpsprop.system import Trace

    prop = stl.parse("always[2:4](x > 0)")
    x = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    x[3] = -0.5  # the only violation inside [2, 4] s is at t = 3 s
    trace = Trace(period=1.0, signals={"x": x}, config={}, fidelity="full",
                  components=())
    j = Oracle(prop, 1.0, ()).judge(trace)
    assert j.violated and j.first_violation_s == 3.0
