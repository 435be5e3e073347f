"""STL properties: parsing with rtamt, judging traces with numpy.

Why this module exists
----------------------
A falsification run judges thousands of simulated traces against one Signal
Temporal Logic property.  rtamt is the reference for STL syntax and
semantics, but its offline evaluator walks Python lists sample by sample (and
its bounded operators are O(N*w)), which dominates the run time.  This module

* parses every property exactly once with rtamt
  (``rtamt.StlDiscreteTimeSpecification``) and turns rtamt's AST into a small
  immutable node tree of our own (the dataclasses below), which the plugin can
  inspect (identifiers, horizon) and rewrite (``Property.bounded``);
* compiles that tree into a numpy evaluator for the fragment that matters in
  practice, with rtamt's discrete-time offline robustness reproduced value
  for value;
* falls back to rtamt itself for everything else (``backend="auto"``) and says
  which operator forced the fallback.

Neither numpy nor rtamt is imported at module import time: the pytest plugin
imports this module when it loads, and most test sessions never judge a trace.

In brief::

    prop = parse("always(x > 0 implies eventually[0:2](y > 0.5))")
    prop.identifiers            # ('x', 'y'): signals and parameters alike
    prop.horizon()              # inf; prop.bounded(10).horizon() == 12.0
    ev = prop.compile(0.01)     # backend "auto": numpy here, rtamt otherwise
    ev.robustness({"x": xs, "y": ys})   # robustness at every sample

The tree (``Property.root``) is made of ``Var``, ``Const``, ``Arith``
(``+ - * / abs sqrt exp pow``), ``Compare``, ``Not``, ``Logic``
(``and or implies iff xor``) and ``Temporal`` (``always eventually until
once historically since prev next rise fall``, with ``Bounds`` in seconds or
None).  The numpy engine covers all of it except ``/ sqrt exp pow next rise
fall``.

Semantics (read off rtamt 0.4.10, ``semantics/stl/discrete_time/offline``)
-------------------------------------------------------------------------
Sample ``k`` is at time ``k * period``; robustness is returned at every
sample.

* ``a < b`` and ``a <= b`` give ``b - a``; ``a > b`` and ``a >= b`` give
  ``a - b`` (strict and non-strict are the same); ``a == b`` gives
  ``-|a - b|``; ``a !== b`` gives ``|a - b|`` (rtamt writes not-equal as
  ``!==``; ``!=`` is a syntax error).
* ``not`` negates; ``and``/``or`` are min/max; ``a implies b`` is
  ``max(-a, b)``; ``iff`` is ``-|a - b|`` and ``xor`` is ``|a - b|``.
* Future operators see a truncated window at the end of the trace:
  ``always[a:b] p`` at ``k`` is the min of ``p`` over samples
  ``k+a .. min(k+b, N-1)``, and ``+inf`` when that is empty (``eventually``:
  max and ``-inf``).  Unbounded ones reach to the last sample.
* Past operators see a truncated window at the start: ``once[a:b] p`` at ``k``
  is the max over ``max(k-b, 0) .. k-a``, ``-inf`` when empty
  (``historically``: min and ``+inf``).
* ``prev p`` is ``+inf`` at sample 0.
* ``p until[a:b] q`` at ``k`` is
  ``max over t in [k+a, k+b], t < N, of min(q[t], min(p[k..t-1]))``:
  the left operand must hold from ``k`` up to but excluding ``t`` (at ``t=k``
  it is not needed at all); ``-inf`` when no ``t`` is left.  Unbounded
  ``until`` takes every ``t >= k``.  ``since`` is the mirror image:
  ``max over t in [k-b, k-a], t >= 0, of min(q[t], min(p[t+1..k]))``.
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
* Bounds beyond the end of the trace simply give truncated (possibly empty)
  windows as above; they are not an error.

rtamt quirks worked around or rejected here (each rejection is a
``PropertyError`` at parse time with a hint, instead of a crash later):
undeclared names (rtamt raises ``KeyError``; we declare every identifier as a
float variable first, found by running rtamt's own ANTLR lexer), characters
the lexer silently drops, ``x.y`` and ``x/y`` (rtamt reads them as one name),
a signal called ``time`` (rtamt's time-stamp column), bounds such as
``[0s:1]`` (rtamt crashes when only the lower bound has a unit), bounds with
``lower > upper``, an unbounded ``unless`` (rtamt crashes), hexadecimal
literals, declarations/assignments (we judge one formula), and a length-1
trace (rtamt's ``evaluate`` raises ``UnboundLocalError``; the rtamt backend
then runs rtamt's own visitor on the one sample).  rtamt's parser also
rejects ``x - 1 > 0`` as ambiguous (it could read ``- 1`` as a negative
literal); the hint says to write ``(x - 1) > 0``, and ``to_text`` puts every
compound in parentheses for the same reason.

Parsing once: ``parse`` lexes and parses with rtamt once and keeps that rtamt
specification inside the Property; every rtamt-backed evaluator of the
property reuses it (setting its sampling period before each evaluation, which
is all the state offline evaluation has, so no ``reset()`` is needed).
Properties made by ``bounded()`` parse their re-printed text lazily, the first
time rtamt is actually needed.

NaN robustness: rtamt's ``iff``/``xor`` of two infinite robustness values of
the same sign give NaN, and Python's ``min``/``max`` then treat NaN depending
on argument order.  The numpy engine reproduces the element-wise operators
exactly; if a NaN reaches a temporal operator it hands that one trace to rtamt
(logged at debug level) rather than imitate the order dependence.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import warnings
from dataclasses import dataclass, field, replace
from decimal import Decimal
from fractions import Fraction
from numbers import Real
from typing import TYPE_CHECKING, Callable, Mapping, Sequence, Union

from pytest_cpsprop.errors import PropertyError, TraceError

if TYPE_CHECKING:  # pragma: no cover - typing only, keeps numpy out of import time
    import numpy as np

log = logging.getLogger("pytest_cpsprop.stl")

__all__ = [
    "Node", "Var", "Const", "Arith", "Compare", "Not", "Logic", "Temporal",
    "Bounds", "Property", "Evaluator", "parse", "as_property", "walk", "to_text",
]

# --------------------------------------------------------------------------
# The node tree
# --------------------------------------------------------------------------

#: Operators the numpy engine evaluates itself.
ARITH_NATIVE = frozenset({"+", "-", "*", "abs"})
LOGIC_OPS = ("and", "or", "implies", "iff", "xor")
COMPARE_OPS = ("<", "<=", ">", ">=", "==", "!==")
FUTURE_OPS = frozenset({"always", "eventually", "until"})
PAST_OPS = frozenset({"once", "historically", "since"})
TEMPORAL_NATIVE = FUTURE_OPS | PAST_OPS | {"prev"}
# rtamt also knows / sqrt exp pow (Arith) and next rise fall (Temporal);
# those are left to rtamt.


class Node:
    """Base of the immutable formula tree."""

    def children(self) -> tuple["Node", ...]:
        return ()


@dataclass(frozen=True)
class Var(Node):
    """A signal (or a parameter, which arrives as a constant signal)."""
    name: str


@dataclass(frozen=True)
class Const(Node):
    value: float


@dataclass(frozen=True)
class Arith(Node):
    """Arithmetic: ``+ - * /`` and ``pow`` (two args), ``abs sqrt exp`` (one)."""
    op: str
    args: tuple[Node, ...]

    def children(self) -> tuple[Node, ...]:
        return self.args


@dataclass(frozen=True)
class Compare(Node):
    op: str  # one of COMPARE_OPS
    left: Node
    right: Node

    def children(self) -> tuple[Node, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class Not(Node):
    arg: Node

    def children(self) -> tuple[Node, ...]:
        return (self.arg,)


@dataclass(frozen=True)
class Logic(Node):
    op: str  # one of LOGIC_OPS
    left: Node
    right: Node

    def children(self) -> tuple[Node, ...]:
        return (self.left, self.right)


@dataclass(frozen=True)
class Bounds:
    """A closed time interval ``[lo, hi]`` in seconds, kept exact."""
    lo: Fraction
    hi: Fraction

    def text(self) -> str:
        return f"[{_decimal_text(self.lo)}:{_decimal_text(self.hi)}]"


@dataclass(frozen=True)
class Temporal(Node):
    """always/eventually/once/historically/prev/next/rise/fall (one arg),
    until/since (two args); ``bounds`` is None when unbounded."""
    op: str
    args: tuple[Node, ...]
    bounds: Bounds | None = None

    def children(self) -> tuple[Node, ...]:
        return self.args


def walk(node: Node):
    """Yield every node of the tree, parents before children."""
    yield node
    for child in node.children():
        yield from walk(child)


# --------------------------------------------------------------------------
# Printing back to rtamt syntax
# --------------------------------------------------------------------------

def _decimal_text(value: Fraction) -> str:
    """Exact decimal text of a fraction whose denominator is 2**i * 5**j."""
    den = value.denominator
    twos = fives = 0
    while den % 2 == 0:
        den //= 2
        twos += 1
    while den % 5 == 0:
        den //= 5
        fives += 1
    if den != 1:
        raise PropertyError(f"time bound {value} s has no exact decimal form")
    digits = max(twos, fives)
    scaled = value.numerator * (10 ** digits // value.denominator)
    sign = "-" if scaled < 0 else ""
    text = str(abs(scaled)).rjust(digits + 1, "0")
    if digits == 0:
        return sign + text
    return f"{sign}{text[:-digits]}.{text[-digits:]}"


def to_text(node: Node) -> str:
    """rtamt syntax for ``node``; every compound is parenthesised because
    rtamt's parser rejects some unparenthesised arithmetic as ambiguous."""
    if isinstance(node, Var):
        return node.name
    if isinstance(node, Const):
        text = repr(float(node.value))
        # A negative literal right after an operator is what rtamt finds
        # ambiguous, so it always gets its own parentheses.
        return f"({text})" if text.startswith("-") else text
    if isinstance(node, Arith):
        args = [to_text(a) for a in node.args]
        if node.op in ("abs", "sqrt", "exp"):
            return f"{node.op}({args[0]})"
        if node.op == "pow":
            return f"pow({args[0]}, {args[1]})"
        return f"({args[0]} {node.op} {args[1]})"
    if isinstance(node, (Compare, Logic)):
        return f"({to_text(node.left)} {node.op} {to_text(node.right)})"
    if isinstance(node, Not):
        return f"not({to_text(node.arg)})"
    if isinstance(node, Temporal):
        bounds = node.bounds.text() if node.bounds is not None else ""
        if len(node.args) == 2:
            return f"({to_text(node.args[0])} {node.op}{bounds} {to_text(node.args[1])})"
        return f"{node.op}{bounds}({to_text(node.args[0])})"
    raise TypeError(f"not an STL node: {node!r}")


# --------------------------------------------------------------------------
# Parsing (rtamt's lexer for the names, rtamt's parser for the tree)
# --------------------------------------------------------------------------

@functools.lru_cache(maxsize=1)
def _load_rtamt() -> None:
    """Import antlr4 and rtamt once.  antlr4's runtime imports ``typing.io``,
    which warns (DeprecationWarning) on Python 3.11; nobody but antlr4 can fix
    that, and under ``filterwarnings = error`` it would fail every parse."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"antlr4.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"rtamt.*")
        import antlr4  # noqa: F401
        import rtamt  # noqa: F401


class _SyntaxProblem(Exception):
    """Raised by our ANTLR listeners; carries a 1-based line and 0-based column."""

    def __init__(self, line: int, column: int, message: str, token: str | None = None,
                 keyword: bool = False):
        super().__init__(message)
        # ANTLR lists every expected token type, many as <INVALID>; the hint
        # says what to write instead, so keep only the first part.
        message = message.split(" expecting ")[0]
        self.line, self.column, self.message, self.token = line, column, message, token
        self.keyword = keyword  # the offending token is a reserved word


@functools.lru_cache(maxsize=1)
def _listener_classes():
    """ANTLR error listeners that raise with a position (built lazily so
    antlr4 is imported only when a property is parsed)."""
    from antlr4.error.ErrorListener import ErrorListener

    class LexerListener(ErrorListener):
        def syntaxError(self, recognizer, offendingSymbol, line, column, msg, e):
            raise _SyntaxProblem(line, column, msg)

    class ParserListener(ErrorListener):
        # Same strictness as rtamt's STLParserErrorListener (it raises on all
        # four), so we accept exactly what rtamt accepts -- plus a position.
        def syntaxError(self, recognizer, offendingSymbol, line, column, msg, e):
            text = getattr(offendingSymbol, "text", None)
            keyword = _is_keyword(recognizer, offendingSymbol)
            # `F > 1`: the parser trips over `>`, but the cause is the name
            # before it, which rtamt reads as an operator.
            index = getattr(offendingSymbol, "tokenIndex", -1)
            if not keyword and index > 0:
                before = recognizer.getTokenStream().get(index - 1)
                if before.text in _NAME_LIKE_KEYWORDS and _is_keyword(recognizer, before):
                    line, column, text, keyword = before.line, before.column, before.text, True
                    msg = f"`{text}` is read as an operator"
            raise _SyntaxProblem(line, column, msg, text, keyword)

        def _at(self, recognizer, index, what):
            token = recognizer.getTokenStream().get(index)
            raise _SyntaxProblem(token.line, token.column, what, token.text)

        def reportAmbiguity(self, recognizer, dfa, startIndex, *rest):
            self._at(recognizer, startIndex, "ambiguous expression")

        def reportAttemptingFullContext(self, recognizer, dfa, startIndex, *rest):
            self._at(recognizer, startIndex, "ambiguous expression")

        def reportContextSensitivity(self, recognizer, dfa, startIndex, *rest):
            self._at(recognizer, startIndex, "ambiguous expression")

    return LexerListener, ParserListener


# Reserved words of rtamt that people use as signal names.
_NAME_LIKE_KEYWORDS = frozenset("G F H O S U W X Y s ms us ns ps".split())


def _is_keyword(recognizer, token) -> bool:
    text, kind = getattr(token, "text", None), getattr(token, "type", None)
    names = recognizer.symbolicNames
    return (bool(text) and text.isalpha() and kind is not None
            and 0 <= kind < len(names) and names[kind] != "Identifier")


# Token types that belong to rtamt specification files, not to one formula.
_FILE_TOKENS = frozenset({
    "ROS_Topic", "Import", "Input", "Output", "Internal", "Constant",
    "DomainTypeReal", "DomainTypeFloat", "DomainTypeLong", "DomainTypeComplex",
    "DomainTypeInt", "DomainTypeBool", "Assertion", "Specification", "From",
    "EQUAL", "SEMICOLON",
})

_DEFAULT_HINT = ("rtamt syntax: `and`, `or`, `not`, `implies`, `always[a:b](...)`, "
                 "`eventually[a:b](...)`, `a until[a:b] b`, `once`, `historically`, "
                 "`since`, `prev`; comparisons `< <= > >= == !==`")


def _error(text: str, line: int | None, column: int, problem: str, hint: str) -> PropertyError:
    """A PropertyError quoting the property, with a caret under the spot
    (``line=None``: rtamt gave no position, so quote without a caret)."""
    if line is None:
        err = PropertyError(f"cannot parse STL property: {problem}\n    {text}\nhint: {hint}")
        err.spec, err.line, err.column, err.hint = text, None, None, hint
        return err
    lines = text.splitlines() or [""]
    shown = lines[line - 1] if 0 < line <= len(lines) else lines[-1]
    caret = " " * max(column, 0) + "^"
    message = (f"cannot parse STL property at {line}:{column + 1}: {problem}\n"
               f"    {shown}\n    {caret}\n"
               f"hint: {hint}")
    err = PropertyError(message)
    err.spec, err.line, err.column, err.hint = text, line, column + 1, hint
    return err


def _hint_for(problem: _SyntaxProblem, text: str) -> str:
    token = problem.token or ""
    if problem.message == "ambiguous expression":
        return ("rtamt's parser refuses this as ambiguous (it can read `- 1` as a "
                "negative literal); put arithmetic in parentheses, e.g. "
                "`(x - 1) > 0` instead of `x - 1 > 0`")
    if token == "<EOF>":
        return "the property ends too early: an operand or a `)` is missing"
    if problem.keyword:
        return (f"`{token}` is a reserved word in rtamt (an operator, a time unit "
                f"such as s/ms/us/ns, or a keyword); rename the signal")
    if problem.message.startswith("token recognition error"):
        return "this character is not part of rtamt's STL syntax"
    return _DEFAULT_HINT


def _lex(text: str):
    """Tokens of ``text`` by rtamt's own lexer; raises on unknown characters
    (rtamt's default listener would print a warning and drop them)."""
    from antlr4 import InputStream
    from rtamt.antlr.parser.stl.LtlLexer import LtlLexer

    lexer = LtlLexer(InputStream(text))
    lexer.removeErrorListeners()
    lexer.addErrorListener(_listener_classes()[0]())
    try:
        tokens = lexer.getAllTokens()
    except _SyntaxProblem as problem:
        raise _error(text, problem.line, problem.column, problem.message,
                     _hint_for(problem, text)) from None
    return [(LtlLexer.symbolicNames[t.type], t) for t in tokens]


def _identifiers(text: str) -> tuple[str, ...]:
    """Every name the formula reads, after checking the tokens for the
    constructs rtamt mishandles (so the error can point at them)."""
    tokens = _lex(text)
    names = set()
    for index, (kind, token) in enumerate(tokens):
        previous = tokens[index - 1][1].text if index else ""
        following = tokens[index + 1][0] if index + 1 < len(tokens) else None
        _check_token(text, kind, token, previous, following)
        if kind == "LBRACK":
            _check_interval(text, tokens, index)
        if kind == "Identifier":
            names.add(token.text)
    return tuple(sorted(names))


def _check_token(text: str, kind: str, token, previous: str, following: str | None) -> None:
    def fail(problem, hint):
        raise _error(text, token.line, token.column, problem, hint)

    if kind == "EQUAL":
        if previous == "!":
            fail("`!=` is not an rtamt operator", "rtamt writes not-equal as `!==`")
        fail("`=` is an assignment in rtamt", "compare with `==`; a property is a single formula")
    if kind in _FILE_TOKENS:
        fail(f"`{token.text}` belongs to an rtamt specification file",
             "write a single STL formula, without declarations, assignments or `;`")
    if kind == "UnlessOperator" and following != "LBRACK":
        fail("`unless` without a time interval", "rtamt crashes on an unbounded `unless`; "
             "write `(p unless[0:T] q)` or `(always(p) or (p until q))`")
    if kind in ("IntegerLiteral", "RealLiteral"):
        try:
            value = float(token.text)
        except ValueError:
            fail(f"rtamt cannot read the number `{token.text}`", "write it in decimal")
        if not math.isfinite(value):
            fail(f"the number `{token.text}` overflows to {value}", "use a finite number")
    if kind == "Identifier":
        name = token.text
        if "." in name or "/" in name:
            fail(f"rtamt reads `{name}` as one name",
                 "field access is not supported and `/` needs spaces around it "
                 "(`x / y`); use plain signal names")
        if name == "time":
            fail("`time` is reserved by rtamt for time stamps", "rename the signal (e.g. `t_s`)")


_UNIT_TOKENS = {"SEC": "s", "MSEC": "ms", "USEC": "us", "NSEC": "ns", "PSEC": "ps"}


def _check_interval(text: str, tokens, start: int) -> None:
    """Check ``[lo unit? : hi unit?]`` the way rtamt will need it; anything
    that is not shaped like an interval is left to the parser."""
    parts, units, i = [], [], start + 1
    while i < len(tokens) and len(parts) < 2:
        kind, token = tokens[i]
        if kind not in ("IntegerLiteral", "RealLiteral"):
            return
        unit = _UNIT_TOKENS.get(tokens[i + 1][0]) if i + 1 < len(tokens) else None
        parts.append(token)
        units.append(unit or "")
        i += 2 if unit else 1
        if len(parts) == 1:
            if i >= len(tokens) or tokens[i][0] not in ("COLON", "COMMA"):
                return
            i += 1
    if len(parts) != 2:
        return
    bracket = tokens[start][1]

    def fail(problem, hint):
        raise _error(text, bracket.line, bracket.column, problem, hint)

    if "ps" in units:
        fail("rtamt has no `ps` time unit at run time", "use s, ms, us or ns")
    if units[0] and not units[1]:
        fail("a unit on the lower time bound only",
             "rtamt fails on `[0s:1]`; give both bounds a unit or neither")
    try:
        lo, hi = (Fraction(Decimal(t.text.replace("_", ""))) * _UNIT_NS[u or units[1] or "s"]
                  for t, u in zip(parts, units))
    except (ArithmeticError, ValueError):
        return  # the parser reports it
    if hi < lo:
        fail(f"the time interval `[{parts[0].text}:{parts[1].text}]` is empty",
             "write bounds as [lower:upper] with lower <= upper")


def _rtamt_parse(text: str, names: Sequence[str]):
    """One rtamt parse: a ready ``StlDiscreteTimeSpecification``."""
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    for name in names:
        spec.declare_var(name, "float")
    spec.spec = text
    # rtamt instantiates this class inside parse(); ours adds positions.
    spec.ast.parserErrorListenerType = _listener_classes()[1]
    try:
        spec.parse()
    except _SyntaxProblem as problem:
        raise _error(text, problem.line, problem.column, problem.message,
                     _hint_for(problem, text)) from None
    except PropertyError:
        raise
    except Exception as exc:  # rtamt raises many kinds on odd input
        message = str(exc).replace("RTAMT Exception: ", "").strip() or type(exc).__name__
        hint = _DEFAULT_HINT
        if "Bound" in message and "not declared" in message:
            hint = "time bounds must be numeric literals (seconds, or with s/ms/us/ns)"
        elif isinstance(exc, AttributeError):
            hint = "rtamt cannot handle this construct (e.g. `unless` needs bounds)"
        raise _error(text, None, 0, f"rtamt rejects the property: {message}", hint) from None
    if len(spec.ast.specs) != 1:
        raise _error(text, None, 0, f"rtamt reads {len(spec.ast.specs)} formulas here",
                     "an operator (`and`, `or`, ...) is probably missing between two parts")
    return spec


_UNIT_NS = {"s": 10 ** 9, "ms": 10 ** 6, "us": 10 ** 3, "ns": 1}


def _bounds_of(rt_node, text: str) -> Bounds:
    """Seconds of an rtamt interval, with rtamt's unit defaulting rules."""
    begin_unit, end_unit = rt_node.begin_unit, rt_node.end_unit
    if not begin_unit:
        begin_unit = end_unit or "s"
        end_unit = end_unit or "s"
    if not end_unit:
        raise _error(text, None, 0, "a unit on the lower time bound only",
                     "rtamt fails on `[0s:1]`; give both bounds a unit or neither")
    if begin_unit not in _UNIT_NS or end_unit not in _UNIT_NS:
        raise _error(text, None, 0, f"unsupported time unit in [{begin_unit}, {end_unit}]",
                     "use s, ms, us or ns")
    lo = Fraction(rt_node.begin) * _UNIT_NS[begin_unit] / 10 ** 9
    hi = Fraction(rt_node.end) * _UNIT_NS[end_unit] / 10 ** 9
    if lo < 0 or hi < lo:
        raise _error(text, None, 0, f"time interval [{_decimal_text(lo)}, {_decimal_text(hi)}] s",
                     "bounds must satisfy 0 <= lower <= upper")
    return Bounds(lo, hi)


@functools.lru_cache(maxsize=1)
def _rtamt_node_table():
    """rtamt node class -> how to convert it.  Order matters: timed classes
    are not subclasses of the untimed ones, but check them first anyway."""
    from rtamt.syntax.node.arithmetic import abs as m_abs, addition, division, exp, \
        multiplication, pow as m_pow, sqrt, subtraction
    from rtamt.syntax.node.ltl import always, conjunction, constant, disjunction, eventually, \
        fall, historically, iff, implies, neg, next as m_next, once, predicate, previous, \
        rise, since, until, variable, xor
    from rtamt.syntax.node.stl import timed_always, timed_eventually, timed_historically, \
        timed_once, timed_since, timed_until

    return [
        (timed_always.TimedAlways, ("temporal", "always", True)),
        (timed_eventually.TimedEventually, ("temporal", "eventually", True)),
        (timed_once.TimedOnce, ("temporal", "once", True)),
        (timed_historically.TimedHistorically, ("temporal", "historically", True)),
        (timed_until.TimedUntil, ("temporal", "until", True)),
        (timed_since.TimedSince, ("temporal", "since", True)),
        (always.Always, ("temporal", "always", False)),
        (eventually.Eventually, ("temporal", "eventually", False)),
        (once.Once, ("temporal", "once", False)),
        (historically.Historically, ("temporal", "historically", False)),
        (until.Until, ("temporal", "until", False)),
        (since.Since, ("temporal", "since", False)),
        (previous.Previous, ("temporal", "prev", False)),
        (m_next.Next, ("temporal", "next", False)),
        (rise.Rise, ("temporal", "rise", False)),
        (fall.Fall, ("temporal", "fall", False)),
        (predicate.Predicate, ("compare", None, None)),
        (variable.Variable, ("var", None, None)),
        (constant.Constant, ("const", None, None)),
        (neg.Neg, ("not", None, None)),
        (conjunction.Conjunction, ("logic", "and", None)),
        (disjunction.Disjunction, ("logic", "or", None)),
        (implies.Implies, ("logic", "implies", None)),
        (iff.Iff, ("logic", "iff", None)),
        (xor.Xor, ("logic", "xor", None)),
        (addition.Addition, ("arith", "+", None)),
        (subtraction.Subtraction, ("arith", "-", None)),
        (multiplication.Multiplication, ("arith", "*", None)),
        (division.Division, ("arith", "/", None)),
        (m_abs.Abs, ("arith", "abs", None)),
        (sqrt.Sqrt, ("arith", "sqrt", None)),
        (exp.Exp, ("arith", "exp", None)),
        (m_pow.Pow, ("arith", "pow", None)),
    ]


def _binary_node_class():
    from rtamt.syntax.node.binary_node import BinaryNode
    return BinaryNode


# rtamt's StlComparisonOperator values (comp_op.py / comp_oper.py agree).
_COMPARE_BY_VALUE = {0: "<", 1: "<=", 2: "==", 3: "!==", 4: ">", 5: ">="}


def _convert(rt_node, text: str) -> Node:
    """rtamt AST -> our node tree."""
    for cls, (kind, op, timed) in _rtamt_node_table():
        if not isinstance(rt_node, cls):
            continue
        # Only the first one or two children: rtamt's Addition, Xor and Neg
        # constructors add their children a second time.
        arity = 2 if isinstance(rt_node, _binary_node_class()) else 1
        kids = [_convert(c, text) for c in rt_node.children[:arity]]
        if kind == "temporal":
            bounds = _bounds_of(rt_node, text) if timed else None
            return Temporal(op, tuple(kids), bounds)
        if kind == "compare":
            return Compare(_COMPARE_BY_VALUE[rt_node.operator.value], kids[0], kids[1])
        if kind == "var":
            return Var(rt_node.var)
        if kind == "const":
            value = float(rt_node.val)
            if not math.isfinite(value):
                raise _error(text, None, 0, f"a numeric literal overflows to {value}",
                             "use a finite number")
            return Const(value)
        if kind == "not":
            return Not(kids[0])
        if kind == "logic":
            return Logic(op, kids[0], kids[1])
        return Arith(op, tuple(kids))
    raise _error(text, None, 0, f"rtamt node {type(rt_node).__name__} is not understood",
                 "this operator is not supported by pytest-cpsprop")


def parse(text: str) -> "Property":
    """Parse an STL formula (rtamt syntax) into a ``Property``.

    Raises ``PropertyError`` quoting the formula with the position
    (line:column), a caret under it and a hint.
    """
    if not isinstance(text, str) or not text.strip():
        raise PropertyError(f"an STL property must be a non-empty string, got {text!r}")
    _load_rtamt()
    names = _identifiers(text)
    spec = _rtamt_parse(text, names)
    root = _convert(spec.ast.specs[0], text)
    return Property(text=text, identifiers=names, root=root, _rtamt=_RtamtHandle(spec))


@functools.lru_cache(maxsize=512)
def _parse_cached(text: str) -> "Property":
    return parse(text)


def as_property(spec: Union[str, "Property"]) -> "Property":
    """``spec`` itself if it is a Property, else the (cached) parse of it."""
    if isinstance(spec, Property):
        return spec
    if isinstance(spec, str):
        return _parse_cached(spec)
    raise PropertyError(f"expected an STL formula string or a Property, got {type(spec).__name__}")


# --------------------------------------------------------------------------
# Property
# --------------------------------------------------------------------------

class _RtamtHandle:
    """The one rtamt specification of a property, parsed at most once.

    Shared by every rtamt-backed evaluator of the property (the sampling
    period is set before each evaluation, under the lock), so compiling for
    several periods never re-parses.
    """

    def __init__(self, spec=None):
        self._spec = spec
        self.lock = threading.Lock()

    def spec(self, prop: "Property"):
        # Called with the lock held.
        if self._spec is None:
            _load_rtamt()
            self._spec = _rtamt_parse(prop.text, prop.identifiers)
        return self._spec


@dataclass(frozen=True)
class Property:
    """A parsed STL property: its text, the names it reads, its node tree."""
    text: str
    identifiers: tuple[str, ...]
    root: Node = field(repr=False)
    _rtamt: _RtamtHandle = field(default_factory=_RtamtHandle, repr=False,
                                 compare=False, hash=False)

    def horizon(self, period: float | None = None) -> float:
        """Future reach in seconds: bounded future operators add their upper
        bound, an unbounded one makes it ``inf``, past operators add 0.
        ``next`` (rtamt-only) adds one sample, i.e. ``period`` if given, else 0."""
        return _horizon(self.root, float(period or 0.0))

    def bounded(self, duration: float) -> "Property":
        """A copy where every unbounded always/eventually/until gets
        ``[0, duration]``; its text is rtamt syntax for the new tree.

        On a trace no longer than ``duration`` the copy has exactly the
        verdicts of the original (windows are cut at the end of the trace
        anyway).  A float duration is snapped like a period, so
        ``30 * 0.1`` means 3 s.
        """
        upper = _seconds(duration)
        if upper < 0:
            raise PropertyError(f"bounded() needs a duration >= 0, got {duration}")
        try:
            _decimal_text(upper)
        except PropertyError:
            raise PropertyError(
                f"bounded(): {duration} s ({upper} s) cannot be written as an rtamt time "
                f"bound (no finite decimal form); any duration >= the trace length gives "
                f"the same verdicts, so pass a rounder one that is a multiple of the period"
            ) from None
        root = _bound_tree(self.root, Bounds(Fraction(0), upper))
        if root == self.root:
            return self
        return Property(text=to_text(root), identifiers=self.identifiers, root=root)

    def to_text(self) -> str:
        return to_text(self.root)

    def always_body(self) -> "Property | None":
        """The body of an outermost ``always`` as a Property (the oracle uses
        its signal to locate the first violation), or None."""
        root = self.root
        if not (isinstance(root, Temporal) and root.op == "always"):
            return None
        body = root.args[0]
        names = tuple(sorted({n.name for n in walk(body) if isinstance(n, Var)}))
        return Property(text=to_text(body), identifiers=names, root=body)

    def unsupported(self) -> Node | None:
        """The first node the numpy engine cannot evaluate, or None."""
        for node in walk(self.root):
            if not _native(node):
                return node
        return None

    def compile(self, period: float, backend: str = "auto") -> "Evaluator":
        """An evaluator for traces sampled every ``period`` seconds."""
        if backend not in ("auto", "numpy", "rtamt"):
            raise PropertyError(f"backend must be 'auto', 'numpy' or 'rtamt', got {backend!r}")
        exact = _exact_period(period)
        samples = _sample_bounds(self.root, exact)  # rejects non-multiples for every backend
        offender = self.unsupported()
        if backend == "rtamt":
            return Evaluator(self, period, exact, "rtamt", "backend='rtamt' was requested", None)
        if offender is not None:
            where = f"operator `{_op_name(offender)}` in `{to_text(offender)}`"
            if backend == "numpy":
                raise PropertyError(
                    f"the numpy backend cannot evaluate {where} of property {self.text!r}; "
                    f"use backend='auto' or 'rtamt'")
            reason = f"{where} is not supported by the numpy engine"
            log.debug("property %r: evaluating with rtamt because %s", self.text, reason)
            return Evaluator(self, period, exact, "rtamt", reason, None)
        program = _build(self.root, samples)
        return Evaluator(self, period, exact, "numpy", None, program)


def _op_name(node: Node) -> str:
    return getattr(node, "op", type(node).__name__)


def _native(node: Node) -> bool:
    if isinstance(node, Arith):
        return node.op in ARITH_NATIVE
    if isinstance(node, Temporal):
        return node.op in TEMPORAL_NATIVE
    return True


def _horizon(node: Node, period: float) -> float:
    below = max((_horizon(c, period) for c in node.children()), default=0.0)
    if isinstance(node, Temporal):
        if node.op in FUTURE_OPS:
            return math.inf if node.bounds is None else below + float(node.bounds.hi)
        if node.op == "next":
            return below + period
    return below


def _bound_tree(node: Node, bounds: Bounds) -> Node:
    kids = tuple(_bound_tree(c, bounds) for c in node.children())
    if isinstance(node, Temporal):
        new_bounds = bounds if node.op in FUTURE_OPS and node.bounds is None else node.bounds
        return replace(node, args=kids, bounds=new_bounds)
    if isinstance(node, Arith):
        return replace(node, args=kids)
    if isinstance(node, (Compare, Logic)):
        return replace(node, left=kids[0], right=kids[1])
    if isinstance(node, Not):
        return Not(kids[0])
    return node


def _snap(value: float) -> Fraction:
    """The simplest fraction within 8 ulps of a float: what a computed time
    such as ``0.1``, ``1/48`` or ``3 * 0.1`` is meant to be."""
    tolerance = 8 * math.ulp(value)
    for digits in range(1, 16):
        candidate = Fraction(value).limit_denominator(10 ** digits)
        if abs(candidate - Fraction(value)) <= tolerance:
            return candidate
    return Fraction(value)


def _seconds(value) -> Fraction:
    """A duration in seconds as an exact fraction (floats are snapped)."""
    if isinstance(value, (Fraction, int)) and not isinstance(value, bool):
        return Fraction(value)
    if isinstance(value, Real) and math.isfinite(float(value)):
        return _snap(float(value))
    raise PropertyError(f"a duration must be a finite number of seconds, got {value!r}")


def _exact_period(period) -> Fraction:
    """The sampling period as a fraction (0.1 -> 1/10, 1/48 -> 1/48)."""
    if isinstance(period, bool) or not isinstance(period, Real) \
            or not math.isfinite(float(period)) or period <= 0:
        raise PropertyError(
            f"the sampling period must be a positive number of seconds, got {period!r}")
    return _seconds(period)


def _sample_bounds(root: Node, period: Fraction) -> dict:
    """Bounds in samples for every bounded operator, keyed by ``id(node)``
    (equal subtrees may share one object, and then share the value too)."""
    out = {}
    for node in walk(root):
        if isinstance(node, Temporal) and node.bounds is not None:
            out[id(node)] = (_to_samples(node, node.bounds.lo, period),
                             _to_samples(node, node.bounds.hi, period))
    return out


def _to_samples(node: Temporal, seconds: Fraction, period: Fraction) -> int:
    count = seconds / period
    if count.denominator == 1:
        return int(count)
    below, above = math.floor(count) * period, math.ceil(count) * period
    raise PropertyError(
        f"the bound {_decimal_text(seconds)} s of `{node.op}{node.bounds.text()}` is not a "
        f"multiple of the sampling period {float(period):g} s ({float(count):.6g} samples); "
        f"rtamt refuses such bounds rather than round them. Use a multiple of the period, "
        f"e.g. {float(below):g} or {float(above):g} s")


# --------------------------------------------------------------------------
# The numpy engine
# --------------------------------------------------------------------------

class _NanReached(Exception):
    """A NaN robustness value reached a temporal operator (see docstring)."""


Program = Callable[[dict, int], "np.ndarray"]


def _build(node: Node, samples: dict) -> Program:
    """Compile ``node`` into a function ``(columns, n) -> robustness``."""
    import numpy as np

    kids = [_build(c, samples) for c in node.children()]
    if isinstance(node, Var):
        name = node.name
        return lambda cols, n: cols[name]
    if isinstance(node, Const):
        value = node.value
        return lambda cols, n: np.full(n, value)
    if isinstance(node, Arith):
        return _build_arith(node.op, kids)
    if isinstance(node, Compare):
        return _build_pair(_COMPARE_FN[node.op], kids)
    if isinstance(node, Not):
        (arg,) = kids
        return lambda cols, n: -arg(cols, n)
    if isinstance(node, Logic):
        return _build_pair(_LOGIC_FN[node.op], kids)
    if isinstance(node, Temporal):
        return _build_temporal(node, kids, samples.get(id(node)))
    raise TypeError(f"not an STL node: {node!r}")


def _build_pair(fn, kids) -> Program:
    left, right = kids
    return lambda cols, n: fn(left(cols, n), right(cols, n))


def _build_arith(op: str, kids) -> Program:
    import numpy as np

    if op == "abs":
        (arg,) = kids
        return lambda cols, n: np.abs(arg(cols, n))
    fn = {"+": np.add, "-": np.subtract, "*": np.multiply}[op]
    return _build_pair(fn, kids)


def _py_min(a, b):
    """Element-wise Python ``min(a, b)``: ``b`` only if ``b < a`` (this is
    what decides NaN and -0.0 cases in rtamt)."""
    import numpy as np
    return np.where(b < a, b, a)


def _py_max(a, b):
    import numpy as np
    return np.where(b > a, b, a)


def _compare_fns():
    import numpy as np
    return {
        "<": lambda a, b: b - a,
        "<=": lambda a, b: b - a,
        ">": lambda a, b: a - b,
        ">=": lambda a, b: a - b,
        "==": lambda a, b: -np.abs(a - b),
        "!==": lambda a, b: np.abs(a - b),
    }


def _logic_fns():
    import numpy as np
    return {
        "and": _py_min,
        "or": _py_max,
        "implies": lambda a, b: _py_max(-a, b),
        # inf - inf is NaN here exactly as in rtamt; silence numpy's warning.
        "iff": lambda a, b: -np.abs(a - b),  # inf - inf is NaN, as in rtamt
        "xor": lambda a, b: np.abs(a - b),
    }


class _LazyTable(dict):
    """Operator tables built on first use, so numpy stays unimported."""

    def __init__(self, factory):
        super().__init__()
        self._factory = factory

    def __missing__(self, key):
        self.update(self._factory())
        return dict.__getitem__(self, key)


_COMPARE_FN = _LazyTable(_compare_fns)
_LOGIC_FN = _LazyTable(_logic_fns)


def _build_temporal(node: Temporal, kids, bounds) -> Program:
    import numpy as np

    op = node.op
    if op == "prev":
        (arg,) = kids
        return lambda cols, n: np.concatenate(([np.inf], arg(cols, n)[:-1]))
    if op in ("until", "since"):
        left, right = kids
        fn = _until if op == "until" else _since
        return lambda cols, n: fn(_no_nan(left(cols, n)), _no_nan(right(cols, n)), bounds)
    (arg,) = kids
    fn = {"always": _always, "eventually": _eventually,
          "once": _once, "historically": _historically}[op]
    return lambda cols, n: fn(_no_nan(arg(cols, n)), bounds)


def _no_nan(values):
    import numpy as np
    if np.isnan(values).any():
        raise _NanReached()
    return values


def _sliding(z, width: int, ufunc, pad: float):
    """``out[i] = ufunc.reduce(z[i:i+width])`` for ``i = 0 .. len(z)-width``,
    in O(len(z)) by van Herk/Gil-Werman: per block of ``width`` samples a
    prefix and a suffix scan, and each window is one suffix plus one prefix."""
    import numpy as np

    if width == 1:
        return z.copy()
    length = len(z)
    blocks = -(-length // width)
    padded = np.full(blocks * width, pad)
    padded[:length] = z
    rows = padded.reshape(blocks, width)
    prefix = ufunc.accumulate(rows, axis=1).ravel()
    suffix = ufunc.accumulate(rows[:, ::-1], axis=1)[:, ::-1].ravel()
    return ufunc(suffix[:length - width + 1], prefix[width - 1:length])


def _future_window(x, lo: int, hi: int, ufunc, pad: float):
    """``out[i] = reduce(x[i+lo .. min(i+hi, n-1)])``, ``pad`` when empty --
    rtamt's truncated window at the end of the trace."""
    import numpy as np

    n = len(x)
    if lo >= n:
        return np.full(n, pad)
    hi = min(hi, n - 1)  # samples past the end are padding anyway
    width = hi - lo + 1
    z = np.concatenate((x[lo:], np.full(width - 1 + lo, pad)))
    return _sliding(z, width, ufunc, pad)[:n]


def _always(x, bounds):
    import numpy as np
    if bounds is None:
        return np.minimum.accumulate(x[::-1])[::-1]
    return _future_window(x, bounds[0], bounds[1], np.minimum, np.inf)


def _eventually(x, bounds):
    import numpy as np
    if bounds is None:
        return np.maximum.accumulate(x[::-1])[::-1]
    return _future_window(x, bounds[0], bounds[1], np.maximum, -np.inf)


# Past operators are future operators on the reversed trace: a window
# [k-b, k-a] becomes [k'+a, k'+b] with k' = N-1-k.
def _historically(x, bounds):
    return _always(x[::-1], bounds)[::-1]


def _once(x, bounds):
    return _eventually(x[::-1], bounds)[::-1]


def _since(left, right, bounds):
    return _until(left[::-1], right[::-1], bounds)[::-1]


def _until(left, right, bounds):
    """rtamt's (timed) until; see the module docstring for the definition.

    ``[a, b]`` reduces to ``[0, b-a]`` shifted by ``a``, because the left
    operand over ``k .. k+a-1`` is needed by every witness ``t``:
    ``U[a,b](k) = min(min(p[k..k+a-1]), U[0,b-a](k+a))``.  Only min/max are
    involved, so the result is bit-identical to rtamt's.
    """
    import numpy as np

    n = len(left)
    if bounds is None:
        return _until_unbounded(left, right)
    lo, hi = bounds
    if lo >= n:
        return np.full(n, -np.inf)
    hi = min(hi, n - 1)
    core = _until_window(left, right, hi - lo)
    if lo == 0:
        return core
    shifted = np.concatenate((core[lo:], np.full(lo, -np.inf)))
    need_left = _future_window(left, 0, lo - 1, np.minimum, np.inf)
    return np.minimum(need_left, shifted)


def _clamp_scan(lo, hi):
    """Compose, along the last axis, the clamps ``y -> min(max(y, lo), hi)``
    from each position to the end of its row, and apply them to ``-inf``.

    Until is the recursion ``u[k] = max(q[k], min(p[k], u[k+1]))`` with
    ``u[N] = -inf``; each step is the clamp to ``[q, max(p, q)]`` and clamps
    compose into clamps, so doubling gives the whole suffix in log2(N)
    vectorised passes instead of a Python loop over samples.
    """
    import numpy as np

    lo, hi = lo.copy(), hi.copy()
    width = lo.shape[-1]
    step = 1
    while step < width:
        inner_lo = np.full_like(lo, -np.inf)
        inner_hi = np.full_like(hi, np.inf)
        inner_lo[..., :-step] = lo[..., step:]
        inner_hi[..., :-step] = hi[..., step:]
        # outer (current span) applied to the inner span's end points
        lo, hi = (np.minimum(np.maximum(inner_lo, lo), hi),
                  np.minimum(np.maximum(inner_hi, lo), hi))
        step *= 2
    return lo


def _until_unbounded(left, right):
    import numpy as np
    return _clamp_scan(right, np.maximum(left, right))


def _until_window(left, right, width: int):
    """``U[0,width](k) = max over t in [k, k+width] of min(q[t], min(p[k..t-1]))``.

    Blocks of ``width`` samples: a witness ``t`` lies in the block of ``k``
    (an until confined to the block) or in the next block (the left operand
    over the rest of ``k``'s block, then a prefix until of the next block up
    to ``k + width``, which sits in the same column one row down).
    """
    import numpy as np

    n = len(left)
    if width == 0:
        return right.copy()
    if width >= n - 1:
        return _until_unbounded(left, right)
    blocks = -(-n // width)
    size = (blocks + 1) * width  # one padding row so "next block" always exists
    p = np.full(size, np.inf)
    q = np.full(size, -np.inf)
    p[:n], q[:n] = left, right
    p, q = p.reshape(-1, width), q.reshape(-1, width)

    within = _clamp_scan(q, np.maximum(p, q))
    rest_of_block = np.minimum.accumulate(p[:, ::-1], axis=1)[:, ::-1]
    left_before = np.concatenate(
        (np.full((p.shape[0], 1), np.inf), np.minimum.accumulate(p, axis=1)[:, :-1]), axis=1)
    prefix_until = np.maximum.accumulate(np.minimum(q, left_before), axis=1)
    next_row = np.concatenate((prefix_until[1:], np.full((1, width), -np.inf)))
    out = np.maximum(within, np.minimum(rest_of_block, next_row))
    return out.ravel()[:n]


# --------------------------------------------------------------------------
# Evaluator
# --------------------------------------------------------------------------

class Evaluator:
    """Judges traces of one property at one sampling period."""

    def __init__(self, prop: Property, period: float, exact_period: Fraction,
                 backend: str, reason: str | None, program: Program | None):
        self.property = prop
        self.period = float(period)
        self.backend = backend
        self.reason = reason
        self._exact_period = exact_period
        self._program = program

    def __repr__(self) -> str:
        return (f"Evaluator({self.property.text!r}, period={self.period}, "
                f"backend={self.backend!r})")

    def robustness(self, trace: Mapping[str, "np.ndarray | Sequence[float]"]) -> "np.ndarray":
        """Robustness at every sample ``0 .. N-1`` (sample ``k`` at ``k*period``)."""
        import numpy as np

        cols, n = self._columns(trace)
        if self._program is None:
            return self._rtamt(cols, n)
        try:
            # inf - inf, overflow to inf: Python floats (rtamt) do this
            # silently, and a warning would be an error under -W error.
            with np.errstate(all="ignore"):
                return np.asarray(self._program(cols, n), dtype=float).copy()
        except _NanReached:
            log.debug("property %r: NaN robustness reached a temporal operator; "
                      "judging this trace with rtamt", self.property.text)
            return self._rtamt(cols, n)

    # -- input checks ------------------------------------------------------

    def _columns(self, trace) -> tuple[dict, int]:
        if not isinstance(trace, Mapping):
            raise TraceError(
                f"a trace must map signal names to samples, got {type(trace).__name__}")
        names = self.property.identifiers
        missing = [name for name in names if name not in trace]
        if missing:
            present = ", ".join(map(repr, sorted(trace))) or "nothing"
            raise TraceError(
                f"the trace lacks {', '.join(map(repr, missing))} read by the property "
                f"{self.property.text!r}; the trace has: {present}")
        cols = {name: self._column(name, trace[name]) for name in names}
        lengths = {name: len(col) for name, col in cols.items()}
        if len(set(lengths.values())) > 1:
            detail = ", ".join(f"{name!r} has {count}" for name, count in lengths.items())
            raise TraceError(f"the signals of the trace differ in length: {detail} samples")
        if cols:
            n = next(iter(lengths.values()))
        else:  # a property without names still needs to know N
            n = min((len(v) for v in trace.values()), default=0)
        if n == 0:
            raise TraceError(f"the trace is empty; property {self.property.text!r} "
                             f"needs at least one sample")
        for name, col in cols.items():
            self._check_finite(name, col)
        return cols, n

    def _column(self, name, values):
        import numpy as np
        try:
            col = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TraceError(f"signal {name!r} is not numeric: {exc}") from None
        if col.ndim != 1:
            raise TraceError(f"signal {name!r} must be one-dimensional, got shape {col.shape}")
        return col

    def _check_finite(self, name, col):
        import numpy as np
        bad = ~np.isfinite(col)
        if bad.any():
            k = int(np.argmax(bad))
            raise TraceError(
                f"signal {name!r} is {col[k]} at sample {k} (t = {k * self.period:g} s); "
                f"the property {self.property.text!r} cannot judge a non-finite value")

    # -- rtamt -------------------------------------------------------------

    def _rtamt(self, cols: dict, n: int):
        import numpy as np

        handle = self.property._rtamt
        dataset = {"time": [k * self.period for k in range(n)]}
        for name, col in cols.items():
            dataset[name] = col.tolist()  # fresh lists: rtamt extends them in place
        with handle.lock:
            spec = handle.spec(self.property)
            # The spec is shared by all evaluators of the property; the period
            # is the only per-evaluator state, so set it every time.
            spec.set_sampling_period(self._exact_period, "s", 0.1)
            try:
                if n >= 2:
                    result = [value for _, value in spec.evaluate(dataset)]
                else:
                    result = _rtamt_single_sample(spec, dataset)
            except Exception as exc:
                raise TraceError(
                    f"rtamt failed on property {self.property.text!r}: "
                    f"{type(exc).__name__}: {exc}") from exc
        return np.asarray(result, dtype=float)


def _rtamt_single_sample(spec, dataset):
    """rtamt's evaluate() crashes on one sample (it checks the spacing of
    consecutive time stamps and there are none); run its visitor directly."""
    interpreter = spec.offline_interpreter
    if not spec.set_ast_flag:
        interpreter.set_ast(spec.ast)
        spec.set_ast_flag = True
    interpreter.set_variable_to_ast_from_dataset(dataset)
    interpreter.ast.offline_results["time"] = dataset["time"]
    return interpreter.visitAst(interpreter.ast, 1)[-1]
