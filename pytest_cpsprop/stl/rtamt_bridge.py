"""rtamt's parser, wrapped: syntax checks with a caret and a hint, one parse,
and the conversion of rtamt's tree into ours.

Why this module exists: rtamt is the reference for STL syntax, but on odd
input it crashes late, prints warnings or silently misreads the formula.
Everything that talks to rtamt's lexer and parser is here, so the rest of
the package sees either a ready rtamt specification with our node tree, or a
``PropertyError`` that quotes the property with the position (line:column),
a caret under it and a hint.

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
then runs rtamt's own visitor on the one sample, see ``evaluate``).  rtamt's
parser also rejects ``x - 1 > 0`` as ambiguous (it could read ``- 1`` as a
negative literal); the hint says to write ``(x - 1) > 0``, and ``to_text``
puts every compound in parentheses for the same reason.

Neither antlr4 nor rtamt is imported when this module loads; ``_load_rtamt``
imports them on the first parse.
"""

from __future__ import annotations

import functools
import math
import threading
import warnings
from collections.abc import Callable, Sequence
from decimal import Decimal
from fractions import Fraction
from typing import Any, NoReturn, Protocol

from pytest_cpsprop.errors import PropertyError

from .ast import Arith, Bounds, Compare, Const, Logic, Node, Not, Temporal, Var, _decimal_text
from .time_units import UNIT_NS, UNIT_OF_TOKEN, UNITS_HINT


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


# --------------------------------------------------------------------------
# Syntax problems: a position, a caret, a hint
# --------------------------------------------------------------------------

class _Token(Protocol):
    """What the checks read of an ANTLR token."""
    text: str
    line: int
    column: int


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
def _listener_classes() -> tuple[type, type]:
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


# Reserved words of rtamt that people use as signal names: operators and the
# time units.
_NAME_LIKE_KEYWORDS = frozenset(["G", "F", "H", "O", "S", "U", "W", "X", "Y",
                                 *UNIT_OF_TOKEN.values()])


def _is_keyword(recognizer: Any, token: Any) -> bool:
    text, kind = getattr(token, "text", None), getattr(token, "type", None)
    names = recognizer.symbolicNames
    return (isinstance(text, str) and text.isalpha() and kind is not None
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

# Found by our token check and again, in case, when converting rtamt's tree.
_LOWER_UNIT_ONLY = ("a unit on the lower time bound only",
                    "rtamt fails on `[0s:1]`; give both bounds a unit or neither")


def _error(text: str, line: int | None, column: int, problem: str, hint: str) -> PropertyError:
    """A PropertyError quoting the property, with a caret under the spot
    (``line=None``: rtamt gave no position, so quote without a caret)."""
    if line is None:
        message = f"cannot parse STL property: {problem}\n    {text}\nhint: {hint}"
        return _located(message, text, None, None, hint)
    lines = text.splitlines() or [""]
    shown = lines[line - 1] if 0 < line <= len(lines) else lines[-1]
    caret = " " * max(column, 0) + "^"
    message = (f"cannot parse STL property at {line}:{column + 1}: {problem}\n"
               f"    {shown}\n    {caret}\n"
               f"hint: {hint}")
    return _located(message, text, line, column + 1, hint)


def _located(message: str, spec: str, line: int | None, column: int | None,
             hint: str) -> PropertyError:
    """A PropertyError that also carries the property and the position, for
    callers that show them their own way.  PropertyError (errors.py) does not
    declare these attributes, so they go in through ``vars()``."""
    err = PropertyError(message)
    vars(err).update(spec=spec, line=line, column=column, hint=hint)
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


def _problem_error(problem: _SyntaxProblem, text: str) -> PropertyError:
    return _error(text, problem.line, problem.column, problem.message, _hint_for(problem, text))


# --------------------------------------------------------------------------
# Tokens: rtamt's lexer for the names, our checks for what rtamt mishandles
# --------------------------------------------------------------------------

def _lex(text: str) -> list[tuple[str, _Token]]:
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
        raise _problem_error(problem, text) from None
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


# Raises the PropertyError for a problem (and its hint) at the token checked.
_Fail = Callable[[str, str], NoReturn]


def _check_token(text: str, kind: str, token: _Token, previous: str,
                 following: str | None) -> None:
    def fail(problem: str, hint: str) -> NoReturn:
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
        _check_number(token, fail)
    if kind == "Identifier":
        _check_name(token.text, fail)


def _check_number(token: _Token, fail: _Fail) -> None:
    try:
        value = float(token.text)
    except ValueError:
        fail(f"rtamt cannot read the number `{token.text}`", "write it in decimal")
    if not math.isfinite(value):
        fail(f"the number `{token.text}` overflows to {value}", "use a finite number")


def _check_name(name: str, fail: _Fail) -> None:
    if "." in name or "/" in name:
        fail(f"rtamt reads `{name}` as one name",
             "field access is not supported and `/` needs spaces around it "
             "(`x / y`); use plain signal names")
    if name == "time":
        fail("`time` is reserved by rtamt for time stamps", "rename the signal (e.g. `t_s`)")


def _check_interval(text: str, tokens: Sequence[tuple[str, _Token]], start: int) -> None:
    """Check ``[lo unit? : hi unit?]`` the way rtamt will need it; anything
    that is not shaped like an interval is left to the parser."""
    shape = _interval_literals(tokens, start)
    if shape is None:
        return
    parts, units = shape
    bracket = tokens[start][1]

    def fail(problem: str, hint: str) -> NoReturn:
        raise _error(text, bracket.line, bracket.column, problem, hint)

    unusable = [unit for unit in units if unit and unit not in UNIT_NS]
    if unusable:
        fail(f"rtamt has no `{unusable[0]}` time unit at run time", UNITS_HINT)
    if units[0] and not units[1]:
        fail(*_LOWER_UNIT_ONLY)
    try:
        lo, hi = (Fraction(Decimal(t.text.replace("_", ""))) * UNIT_NS[u or units[1] or "s"]
                  for t, u in zip(parts, units, strict=True))
    except (ArithmeticError, ValueError):
        return  # the parser reports it
    if hi < lo:
        fail(f"the time interval `[{parts[0].text}:{parts[1].text}]` is empty",
             "write bounds as [lower:upper] with lower <= upper")


def _interval_literals(tokens: Sequence[tuple[str, _Token]],
                       start: int) -> tuple[list[_Token], list[str]] | None:
    """The two numbers of ``[lo unit? : hi unit?]`` opening at ``start`` and
    their units ("" for none), or None if the tokens are not shaped so."""
    parts: list[_Token] = []
    units: list[str] = []
    i = start + 1
    while i < len(tokens) and len(parts) < 2:
        kind, token = tokens[i]
        if kind not in ("IntegerLiteral", "RealLiteral"):
            return None
        unit = UNIT_OF_TOKEN.get(tokens[i + 1][0]) if i + 1 < len(tokens) else None
        parts.append(token)
        units.append(unit or "")
        i += 2 if unit else 1
        if len(parts) == 1:
            if i >= len(tokens) or tokens[i][0] not in ("COLON", "COMMA"):
                return None
            i += 1
    if len(parts) != 2:
        return None
    return parts, units


# --------------------------------------------------------------------------
# The rtamt parse
# --------------------------------------------------------------------------

def _rtamt_parse(text: str, names: Sequence[str]) -> Any:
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
        raise _problem_error(problem, text) from None
    except PropertyError:
        raise
    except Exception as exc:  # rtamt raises many kinds on odd input
        raise _rejection(exc, text) from None
    if len(spec.ast.specs) != 1:
        raise _error(text, None, 0, f"rtamt reads {len(spec.ast.specs)} formulas here",
                     "an operator (`and`, `or`, ...) is probably missing between two parts")
    return spec


def _rejection(exc: Exception, text: str) -> PropertyError:
    """The PropertyError for an exception rtamt's parser raised on ``text``."""
    message = str(exc).replace("RTAMT Exception: ", "").strip() or type(exc).__name__
    hint = _DEFAULT_HINT
    if "Bound" in message and "not declared" in message:
        hint = "time bounds must be numeric literals (seconds, or with s/ms/us/ns)"
    elif isinstance(exc, AttributeError):
        hint = "rtamt cannot handle this construct (e.g. `unless` needs bounds)"
    return _error(text, None, 0, f"rtamt rejects the property: {message}", hint)


class _RtamtHandle:
    """The one rtamt specification of a property, parsed at most once.

    Shared by every rtamt-backed evaluator of the property (the sampling
    period is set before each evaluation, under the lock), so compiling for
    several periods never re-parses.
    """

    def __init__(self, spec: Any = None):
        self._spec = spec
        self.lock = threading.Lock()

    def spec(self, text: str, names: Sequence[str]) -> Any:
        """The specification of the property ``text`` reading ``names``."""
        # Called with the lock held.
        if self._spec is None:
            _load_rtamt()
            self._spec = _rtamt_parse(text, names)
        return self._spec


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
        raise _error(text, None, 0, *_LOWER_UNIT_ONLY)
    if begin_unit not in UNIT_NS or end_unit not in UNIT_NS:
        raise _error(text, None, 0, f"unsupported time unit in [{begin_unit}, {end_unit}]",
                     UNITS_HINT)
    lo = Fraction(rt_node.begin) * UNIT_NS[begin_unit] / 10 ** 9
    hi = Fraction(rt_node.end) * UNIT_NS[end_unit] / 10 ** 9
    if lo < 0 or hi < lo:
        raise _error(text, None, 0, f"time interval [{_decimal_text(lo)}, {_decimal_text(hi)}] s",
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
    raise _error(text, None, 0, f"rtamt node {type(rt_node).__name__} is not understood",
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
            raise _error(text, None, 0, f"a numeric literal overflows to {value}",
                         "use a finite number")
        return Const(value)
    if kind == "not":
        return Not(kids[0])
    if kind == "logic":
        return Logic(op, kids[0], kids[1])
    return Arith(op, tuple(kids))

