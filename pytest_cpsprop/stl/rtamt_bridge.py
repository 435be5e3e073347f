"""rtamt, the optional reference: loading it, handing it a property, reading
its tree back.

Why this module exists: the plugin parses and judges properties itself
(``syntax``, ``evaluate``); rtamt is the reference implementation the
differential tests compare with, and the backend ``--cps-stl-backend=rtamt``.
It is an optional dependency (the extra ``rtamt``): its antlr4 4.7 runtime
does not import on Python 3.13+.  Everything that talks to rtamt is here, so
the rest of the package never imports it, and asking for it where it cannot
be imported is one clear error (``rtamt_problem``, ``require_rtamt``).  The
check whether it imports at all is ``extras.rtamt_problem``, next to the
other optional packages, which the options ask at start-up without loading
this package.

What rtamt is handed: not the user's text but ``rtamt_text(root)``, our
tree printed with every compound in parentheses and ``iff``/``xor`` spelled
out by their sound definitions, so that both backends judge the same tree
with the same semantics (``docs/properties.md``).  rtamt's own ``iff`` is
``-|a - b|``, which calls "both hold" a violation, and NaN for two infinities
of the same sign.

rtamt quirks worked around here: undeclared names (rtamt raises
``KeyError``; every name is declared a float first), its default error
listeners that print and go on (ours raise), and a length-1 trace (rtamt's
``evaluate`` raises ``UnboundLocalError``; ``evaluate`` then runs rtamt's
visitor on the one sample).

Neither antlr4 nor rtamt is imported when this module loads; ``_load_rtamt``
imports them on first use.
"""

from __future__ import annotations

import functools
import math
import threading
import warnings
from collections.abc import Sequence
from fractions import Fraction
from typing import Any

from pytest_cpsprop.errors import PropertyError
from pytest_cpsprop.extras import RTAMT_HINT, rtamt_problem

from .ast import (
    Arith,
    Bounds,
    Compare,
    Const,
    Logic,
    Node,
    Not,
    Temporal,
    Var,
    _decimal_text,
    to_text,
)
from .syntax import syntax_error
from .time_units import UNIT_NS, UNITS_HINT


@functools.lru_cache(maxsize=1)
def _load_rtamt() -> None:
    """Import antlr4 and rtamt once.  antlr4's runtime imports ``typing.io``,
    which warns (DeprecationWarning) on Python 3.11 and 3.12 and is gone on
    3.13; nobody but antlr4 can fix that, and under ``filterwarnings = error``
    the warning would fail every parse.  Raises ``PropertyError`` saying why
    rtamt cannot be used and what to install."""
    problem = rtamt_problem()
    if problem is not None:
        raise PropertyError(f"the rtamt backend cannot be used: {problem}; {RTAMT_HINT}")


def rtamt_available() -> bool:
    """True when rtamt and its antlr4 runtime import here."""
    return rtamt_problem() is None


# --------------------------------------------------------------------------
# What rtamt is handed
# --------------------------------------------------------------------------

def sound(node: Node) -> Node:
    """``node`` with ``iff`` and ``xor`` spelled out by the sound definitions
    the numpy engine uses: ``a iff b`` is ``(a implies b) and (b implies a)``,
    ``a xor b`` its negation."""
    kids = tuple(sound(child) for child in node.children())
    if isinstance(node, Logic):
        left, right = kids
        if node.op in ("iff", "xor"):
            both = Logic("and", Logic("implies", left, right), Logic("implies", right, left))
            return both if node.op == "iff" else Not(both)
        return Logic(node.op, left, right)
    if isinstance(node, Compare):
        return Compare(node.op, kids[0], kids[1])
    if isinstance(node, Not):
        return Not(kids[0])
    if isinstance(node, Arith):
        return Arith(node.op, kids)
    if isinstance(node, Temporal):
        return Temporal(node.op, kids, node.bounds)
    return node


def rtamt_text(root: Node) -> str:
    """The rtamt text for our tree, with the sound ``iff``/``xor``."""
    return to_text(sound(root))


# --------------------------------------------------------------------------
# Parse errors from rtamt's ANTLR parser
# --------------------------------------------------------------------------

class _SyntaxProblem(Exception):
    """Raised by our ANTLR listeners; carries a 1-based line and 0-based column."""

    def __init__(self, line: int, column: int, message: str):
        super().__init__(message)
        # ANTLR lists every expected token type; keep only the first part.
        self.line, self.column = line, column
        self.message = message.split(" expecting ")[0]


@functools.lru_cache(maxsize=1)
def _listener_class() -> type:
    """An ANTLR error listener that raises with a position, as strict as
    rtamt's own STLParserErrorListener (it raises on all four), so rtamt's
    parse either succeeds or raises (built lazily: it needs antlr4)."""
    from antlr4.error.ErrorListener import ErrorListener

    class ParserListener(ErrorListener):
        def syntaxError(self, recognizer, offendingSymbol, line, column, msg, e):
            raise _SyntaxProblem(line, column, msg)

        def _at(self, recognizer, index, what):
            token = recognizer.getTokenStream().get(index)
            raise _SyntaxProblem(token.line, token.column, what)

        def reportAmbiguity(self, recognizer, dfa, startIndex, *rest):
            self._at(recognizer, startIndex, "ambiguous expression")

        def reportAttemptingFullContext(self, recognizer, dfa, startIndex, *rest):
            self._at(recognizer, startIndex, "ambiguous expression")

        def reportContextSensitivity(self, recognizer, dfa, startIndex, *rest):
            self._at(recognizer, startIndex, "ambiguous expression")

    return ParserListener


def _rtamt_parse(text: str, names: Sequence[str]) -> Any:
    """One rtamt parse: a ready ``StlDiscreteTimeSpecification``."""
    _load_rtamt()
    import rtamt

    spec = rtamt.StlDiscreteTimeSpecification()
    for name in names:
        spec.declare_var(name, "float")
    spec.spec = text
    # rtamt instantiates this class inside parse(); ours raises with a position.
    spec.ast.parserErrorListenerType = _listener_class()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # rtamt's lexer prints and drops bad characters
            spec.parse()
    except _SyntaxProblem as problem:
        raise syntax_error(text, problem.line, problem.column,
                           f"rtamt: {problem.message}", "rtamt's parser refuses this") from None
    except Exception as exc:  # rtamt raises many kinds on odd input
        message = str(exc).replace("RTAMT Exception: ", "").strip() or type(exc).__name__
        raise syntax_error(text, None, 0, f"rtamt rejects the property: {message}",
                           "rtamt's parser refuses this") from None
    if len(spec.ast.specs) != 1:
        raise syntax_error(text, None, 0, f"rtamt reads {len(spec.ast.specs)} formulas here",
                           "an operator (`and`, `or`, ...) is probably missing between two parts")
    return spec


def rtamt_tree(text: str, names: Sequence[str]) -> Node:
    """rtamt's own reading of ``text`` (declaring ``names``), as our tree:
    what the differential tests compare our parser with."""
    spec = _rtamt_parse(text, names)
    return _convert(spec.ast.specs[0], text)


class _RtamtHandle:
    """The one rtamt specification of a property, parsed at most once, the
    first time the rtamt backend judges a trace.

    Shared by every rtamt-backed evaluator of the property (the sampling
    period is set before each evaluation, under the lock), so compiling for
    several periods never re-parses.
    """

    def __init__(self, spec: Any = None):
        self._spec = spec
        self.lock = threading.Lock()

    def spec(self, root: Node, names: Sequence[str]) -> Any:
        """The specification of the property with tree ``root`` reading ``names``."""
        # Called with the lock held.
        if self._spec is None:
            self._spec = _rtamt_parse(rtamt_text(root), names)
        return self._spec


def nan_node(spec: Any) -> Node | None:
    """The smallest sub-formula whose robustness rtamt computed as NaN in its
    last evaluation (as our tree), or None.  rtamt keeps every node's values
    in ``offline_results``."""
    results = getattr(getattr(spec.offline_interpreter, "ast", None), "offline_results", {})
    bad = [node for node, values in results.items() if not isinstance(node, str)
           and any(isinstance(v, float) and math.isnan(v) for v in values)]
    bad_ids = {id(node) for node in bad}
    for node in bad:
        if not any(id(child) in bad_ids for child in node.children):
            return _convert(node, "")
    return None


# --------------------------------------------------------------------------
# rtamt's tree -> ours
# --------------------------------------------------------------------------

def _bounds_of(rt_node: Any, text: str) -> Bounds:
    """Seconds of an rtamt interval, with rtamt's unit defaulting rules."""
    begin_unit, end_unit = rt_node.begin_unit, rt_node.end_unit
    if not begin_unit:
        begin_unit = end_unit or "s"
        end_unit = end_unit or "s"
    if not end_unit:
        raise syntax_error(text, None, 0, "a unit on the lower time bound only",
                           "give both bounds a unit or neither")
    if begin_unit not in UNIT_NS or end_unit not in UNIT_NS:
        raise syntax_error(text, None, 0,
                           f"unsupported time unit in [{begin_unit}, {end_unit}]", UNITS_HINT)
    lo = Fraction(rt_node.begin) * UNIT_NS[begin_unit] / 10 ** 9
    hi = Fraction(rt_node.end) * UNIT_NS[end_unit] / 10 ** 9
    if lo < 0 or hi < lo:
        raise syntax_error(text, None, 0,
                           f"time interval [{_decimal_text(lo)}, {_decimal_text(hi)}] s",
                           "bounds must satisfy 0 <= lower <= upper")
    return Bounds(lo, hi)


# How an rtamt node converts: (kind, our operator, whether it has bounds).
# ("" and False where the kind needs no operator or has no bounds.)
_Conversion = tuple[str, str, bool]


@functools.lru_cache(maxsize=1)
def _rtamt_node_table() -> list[tuple[type[Any], _Conversion]]:
    """rtamt node class -> how to convert it.  Order matters: timed classes
    are not subclasses of the untimed ones, but check them first anyway."""
    from rtamt.syntax.node.arithmetic import abs as m_abs
    from rtamt.syntax.node.arithmetic import (
        addition,
        division,
        exp,
        multiplication,
        sqrt,
        subtraction,
    )
    from rtamt.syntax.node.arithmetic import pow as m_pow
    from rtamt.syntax.node.ltl import (
        always,
        conjunction,
        constant,
        disjunction,
        eventually,
        fall,
        historically,
        iff,
        implies,
        neg,
        once,
        predicate,
        previous,
        rise,
        since,
        until,
        variable,
        xor,
    )
    from rtamt.syntax.node.ltl import next as m_next
    from rtamt.syntax.node.stl import (
        timed_always,
        timed_eventually,
        timed_historically,
        timed_once,
        timed_since,
        timed_until,
    )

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
        (predicate.Predicate, ("compare", "", False)),
        (variable.Variable, ("var", "", False)),
        (constant.Constant, ("const", "", False)),
        (neg.Neg, ("not", "", False)),
        (conjunction.Conjunction, ("logic", "and", False)),
        (disjunction.Disjunction, ("logic", "or", False)),
        (implies.Implies, ("logic", "implies", False)),
        (iff.Iff, ("logic", "iff", False)),
        (xor.Xor, ("logic", "xor", False)),
        (addition.Addition, ("arith", "+", False)),
        (subtraction.Subtraction, ("arith", "-", False)),
        (multiplication.Multiplication, ("arith", "*", False)),
        (division.Division, ("arith", "/", False)),
        (m_abs.Abs, ("arith", "abs", False)),
        (sqrt.Sqrt, ("arith", "sqrt", False)),
        (exp.Exp, ("arith", "exp", False)),
        (m_pow.Pow, ("arith", "pow", False)),
    ]


def _binary_node_class() -> type:
    from rtamt.syntax.node.binary_node import BinaryNode
    return BinaryNode


# rtamt's StlComparisonOperator values (comp_op.py / comp_oper.py agree).
_COMPARE_BY_VALUE = {0: "<", 1: "<=", 2: "==", 3: "!==", 4: ">", 5: ">="}


def _convert(rt_node: Any, text: str) -> Node:
    """rtamt AST -> our node tree."""
    for cls, (kind, op, timed) in _rtamt_node_table():
        if not isinstance(rt_node, cls):
            continue
        # Only the first one or two children: rtamt's Addition, Xor and Neg
        # constructors add their children a second time.
        arity = 2 if isinstance(rt_node, _binary_node_class()) else 1
        kids = [_convert(c, text) for c in rt_node.children[:arity]]
        return _node_of(kind, op, timed, kids, rt_node, text)
    raise syntax_error(text, None, 0, f"rtamt node {type(rt_node).__name__} is not understood",
                       "this operator is not supported by pytest-cpsprop")


def _node_of(kind: str, op: str, timed: bool, kids: list[Node],
             rt_node: Any, text: str) -> Node:
    """Our node for ``rt_node``, converted as ``(kind, op, timed)`` says."""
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
            raise syntax_error(text, None, 0, f"a numeric literal overflows to {value}",
                               "use a finite number")
        return Const(value)
    if kind == "not":
        return Not(kids[0])
    if kind == "logic":
        return Logic(op, kids[0], kids[1])
    return Arith(op, tuple(kids))

