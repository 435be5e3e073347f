"""Time in STL properties: units, exact seconds, bounds in samples.

Why this module exists: time bounds are written in seconds (or with a unit)
but judged in samples, and rtamt never rounds one into the other.  Getting
that exactly right needs exact arithmetic (fractions) and one table of the
units rtamt knows; both the parser and ``Property.compile`` use them, so they
live here, once.

* Time bounds are in seconds (units ``s``, ``ms``, ``us``, ``ns`` are
  converted) and become sample counts ``bound / period``.  rtamt does not
  round: a bound that is not an exact multiple of the period raises
  "The operator bound must be a multiple of the sampling period".  We keep
  that rule -- never silently round -- and raise ``PropertyError`` from
  ``Property.compile`` naming the operator, the bound and the nearest valid
  bounds.  The comparison is exact (fractions), with one deliberate
  difference: a float period is read as the simplest fraction within a few
  ulps of it, so ``1/48`` means exactly 1/48 s.  (rtamt multiplies the float
  by 10**9 and then asks for exact divisibility, so with the float ``1/48``
  it rejects every non-zero bound; our rtamt backend hands rtamt the same
  exact fraction, so both backends agree.)
"""

from __future__ import annotations

import math
from fractions import Fraction
from numbers import Real

from pytest_cpsprop.errors import PropertyError

from .ast import Bounds, Node, Temporal, _decimal_text, walk

#: rtamt's time units: its lexer's token type, the unit as written, and the
#: unit in nanoseconds.  ``ps`` is None: rtamt's lexer knows it, but its
#: evaluator has no such unit, so the parser rejects it.
TIME_UNITS: tuple[tuple[str, str, int | None], ...] = (
    ("SEC", "s", 10 ** 9),
    ("MSEC", "ms", 10 ** 6),
    ("USEC", "us", 10 ** 3),
    ("NSEC", "ns", 1),
    ("PSEC", "ps", None),
)
#: lexer token type -> unit, for every unit rtamt's lexer reads
UNIT_OF_TOKEN = {token: unit for token, unit, _ in TIME_UNITS}
#: unit -> nanoseconds, for the units rtamt can evaluate
UNIT_NS = {unit: ns for _, unit, ns in TIME_UNITS if ns is not None}
#: The hint for an unusable unit: "use s, ms, us or ns".
UNITS_HINT = f"use {', '.join(list(UNIT_NS)[:-1])} or {list(UNIT_NS)[-1]}"


def _snap(value: float) -> Fraction:
    """The simplest fraction within 8 ulps of a float: what a computed time
    such as ``0.1``, ``1/48`` or ``3 * 0.1`` is meant to be."""
    tolerance = 8 * math.ulp(value)
    for digits in range(1, 16):
        candidate = Fraction(value).limit_denominator(10 ** digits)
        if abs(candidate - Fraction(value)) <= tolerance:
            return candidate
    return Fraction(value)


def _seconds(value: object) -> Fraction:
    """A duration in seconds as an exact fraction (floats are snapped)."""
    if isinstance(value, (Fraction, int)) and not isinstance(value, bool):
        return Fraction(value)
    if isinstance(value, Real) and math.isfinite(float(value)):
        return _snap(float(value))
    raise PropertyError(f"a duration must be a finite number of seconds, got {value!r}")


def _exact_period(period: object) -> Fraction:
    """The sampling period as a fraction (0.1 -> 1/10, 1/48 -> 1/48)."""
    if isinstance(period, bool) or not isinstance(period, Real) \
            or not math.isfinite(float(period)) or period <= 0:
        raise PropertyError(
            f"the sampling period must be a positive number of seconds, got {period!r}")
    return _seconds(period)


def _sample_bounds(root: Node, period: Fraction) -> dict[int, tuple[int, int]]:
    """Bounds in samples for every bounded operator, keyed by ``id(node)``
    (equal subtrees may share one object, and then share the value too)."""
    out = {}
    for node in walk(root):
        if isinstance(node, Temporal) and node.bounds is not None:
            out[id(node)] = (_to_samples(node.op, node.bounds, node.bounds.lo, period),
                             _to_samples(node.op, node.bounds, node.bounds.hi, period))
    return out


def _to_samples(op: str, bounds: Bounds, seconds: Fraction, period: Fraction) -> int:
    """``seconds`` (one end of ``op``'s ``bounds``) as a whole number of samples."""
    count = seconds / period
    if count.denominator == 1:
        return int(count)
    below, above = math.floor(count) * period, math.ceil(count) * period
    raise PropertyError(
        f"the bound {_decimal_text(seconds)} s of `{op}{bounds.text()}` is not a "
        f"multiple of the sampling period {float(period):g} s ({float(count):.6g} samples); "
        f"rtamt refuses such bounds rather than round them. Use a multiple of the period, "
        f"e.g. {float(below):g} or {float(above):g} s")
