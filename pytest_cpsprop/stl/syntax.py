"""The STL syntax: our own lexer and precedence-climbing parser.

Why this module exists: rtamt's ANTLR parser needs the antlr4 4.7 runtime,
which does not import on Python 3.13, and it is slow, strict in odd places
(``x - 1 > 0`` is "ambiguous") and silently wrong in others (it reads
``a - b + c`` as ``a - (b + c)``).  This module reads the language rtamt's
discrete-time STL accepts, with rtamt's operator precedence for everything
but arithmetic, into the tree of ``ast``, and reports every problem as a
``PropertyError`` quoting the property with the position (line:column), a
caret under it and a hint.  It imports nothing but the standard library.

The grammar, from the loosest binding to the tightest (binary operators are
left-associative, as in rtamt)::

    xor  <  iff, <->  <  implies, ->, =>  <  or, |, ||  <  and, &, &&
         <  since, S  <  unless, W  <  until, U          (each with [a:b] or not)
         <  prefix: not ! always G eventually F historically H once O prev Y next X
         <  comparison  < <= > >= == !==
         <  + -  <  * /  <  unary minus
    primary: name, number, ( e ), abs(e), sqrt(e), exp(e), pow(e, e), rise(e), fall(e)

A prefix operator takes what follows it up to and including arithmetic and
comparisons, so ``always x > 0 and y > 0`` is ``always(x > 0) and (y > 0)``
and ``not x > 0`` is ``not(x > 0)``.

Forms beyond rtamt's, as users bring them from other tools: ``=>`` for
implies, ``&&`` and ``||``; arithmetic with the usual precedence (``* /``
before ``+ -``, each pair left-associative), so ``y5 - y4 <= 40`` needs no
parentheses; unary minus on any operand (``-x`` is ``(-1.0) * x``).  Bounds
may be written ``[a:b]`` or ``[a,b]`` (rtamt reads both).

Refused with a hint, as before (``docs/properties.md``): ``!=`` (write
``!==``), ``=`` and anything of an rtamt specification file, names that are
reserved words (the operators, the single letters ``G F H O S U W X Y``, the
units), ``time``, names with ``.`` or ``/`` (rtamt reads ``x/y`` as one
name), bounds that are not numeric literals, with a unit on the lower bound
only, negative or empty, an unbounded ``unless``, hexadecimal or binary
numbers, numbers that overflow, and characters outside the syntax.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from fractions import Fraction
from typing import NoReturn

from pytest_cpsprop.errors import PropertyError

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
    walk,
)
from .time_units import UNIT_NS, UNITS_HINT

# --------------------------------------------------------------------------
# Errors: a position, a caret, a hint
# --------------------------------------------------------------------------

DEFAULT_HINT = ("STL syntax: `and`, `or`, `not`, `implies` (or `->`, `=>`), `iff` (`<->`), "
                "`always[a:b](...)`, `eventually[a:b](...)`, `p until[a:b] q`, `once`, "
                "`historically`, `since`, `prev`; comparisons `< <= > >= == !==`")

RESERVED_HINT = ("`{}` is a reserved word of the STL syntax (an operator, a time unit "
                 "such as s/ms/us/ns, or a keyword); rename the signal")


def syntax_error(text: str, line: int | None, column: int, problem: str,
                 hint: str) -> PropertyError:
    """A PropertyError quoting the property, with a caret under ``line``:``column``
    (1-based line, 0-based column; ``line=None``: no position, no caret)."""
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


# --------------------------------------------------------------------------
# Tokens
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Token:
    kind: str    # see _WORDS and _SYMBOLS; also NAME, INT, REAL, EOF
    text: str
    line: int    # 1-based
    column: int  # 0-based
    start: int   # offset in the text
    end: int


#: Reserved words and their token kinds (rtamt's lexer, plus nothing).
_WORDS: dict[str, str] = {
    "not": "NOT", "and": "AND", "or": "OR", "implies": "IMPLIES", "iff": "IFF",
    "xor": "XOR", "rise": "RISE", "fall": "FALL",
    "always": "ALWAYS", "G": "ALWAYS", "eventually": "EVENTUALLY", "F": "EVENTUALLY",
    "until": "UNTIL", "U": "UNTIL", "unless": "UNLESS", "W": "UNLESS",
    "historically": "HISTORICALLY", "H": "HISTORICALLY", "once": "ONCE", "O": "ONCE",
    "since": "SINCE", "S": "SINCE", "next": "NEXT", "X": "NEXT", "prev": "PREV", "Y": "PREV",
    "s_next": "S_NEXT", "sX": "S_NEXT", "s_prev": "S_PREV", "sY": "S_PREV",
    "abs": "ABS", "sqrt": "SQRT", "exp": "EXP", "pow": "POW",
    "s": "UNIT", "ms": "UNIT", "us": "UNIT", "ns": "UNIT", "ps": "UNIT",
    "true": "BOOL", "TRUE": "BOOL", "false": "BOOL", "FALSE": "BOOL",
    **dict.fromkeys(("topic", "import", "input", "output", "internal", "const", "real",
                     "float", "long", "complex", "int", "bool", "assertion",
                     "specification", "from"), "FILE"),
}

#: Reserved words people use as signal names: the one-letter operators and the
#: units.  After one of them, a parse error is blamed on the name.
NAME_LIKE = frozenset({"G", "F", "H", "O", "S", "U", "W", "X", "Y", "s", "ms", "us", "ns", "ps"})

#: Symbols, longest first (maximal munch).
_SYMBOLS: tuple[tuple[str, str], ...] = (
    ("!==", "NEQ"), ("<->", "IFF"),
    ("==", "EQ"), (">=", "GE"), ("<=", "LE"), ("->", "IMPLIES"), ("=>", "IMPLIES"),
    ("&&", "AND"), ("||", "OR"),
    ("!", "NOT"), ("&", "AND"), ("|", "OR"), (">", "GT"), ("<", "LT"), ("=", "ASSIGN"),
    ("+", "PLUS"), ("-", "MINUS"), ("*", "TIMES"), ("/", "DIVIDE"),
    ("(", "LPAREN"), (")", "RPAREN"), ("[", "LBRACK"), ("]", "RBRACK"),
    (":", "COLON"), (",", "COMMA"), (";", "SEMICOLON"),
    ("{", "LBRACE"), ("}", "RBRACE"), (".", "DOT"), ("@", "AT"),
)

_DIGITS = r"[0-9](?:[0-9_]*[0-9])?"
_EXPONENT = r"[eE][+-]?[0-9]+"
# rtamt's IntegerLiteral and RealLiteral; the longer match wins, an integer
# on a tie, as in an ANTLR lexer.
_INT = re.compile(r"0[xX][0-9a-fA-F](?:[0-9a-fA-F_]*[0-9a-fA-F])?"
                  r"|0[bB][01](?:[01_]*[01])?|[1-9](?:[0-9_]*[0-9])?|0")
_REAL = re.compile(rf"{_DIGITS}\.(?:{_DIGITS})?(?:{_EXPONENT})?"
                   rf"|\.{_DIGITS}(?:{_EXPONENT})?|{_DIGITS}{_EXPONENT}")
_NAME = re.compile(r"[A-Za-z_$][A-Za-z_$0-9./]*")
_SPACE = re.compile(r"[ \t\r\f\n]+|/\*.*?\*/|//[^\r\n]*", re.DOTALL)


def tokenize(text: str) -> list[Token]:
    """The tokens of ``text``, ending with an EOF token."""
    tokens: list[Token] = []
    pos, line, line_start = 0, 1, 0
    n = len(text)
    while pos < n:
        match = _SPACE.match(text, pos)
        if match:
            skipped = match.group()
            if "\n" in skipped:
                line += skipped.count("\n")
                line_start = pos + skipped.rindex("\n") + 1
            pos = match.end()
            continue
        kind, end = _token_at(text, pos)
        if kind is None:
            char = text[pos]
            raise syntax_error(text, line, pos - line_start,
                               f"unexpected character {char!r}",
                               "this character is not part of rtamt's STL syntax")
        tokens.append(Token(kind, text[pos:end], line, pos - line_start, pos, end))
        pos = end
    tokens.append(Token("EOF", "<EOF>", line, n - line_start, n, n))
    return tokens


def _token_at(text: str, pos: int) -> tuple[str | None, int]:
    """The kind and end of the token starting at ``pos`` (None if there is none)."""
    integer, real = _INT.match(text, pos), _REAL.match(text, pos)
    if integer or real:
        int_end = integer.end() if integer else -1
        real_end = real.end() if real else -1
        return ("INT", int_end) if int_end >= real_end else ("REAL", real_end)
    name = _NAME.match(text, pos)
    if name:
        return _WORDS.get(name.group(), "NAME"), name.end()
    for symbol, kind in _SYMBOLS:
        if text.startswith(symbol, pos):
            return kind, pos + len(symbol)
    return None, pos


# --------------------------------------------------------------------------
# The parser
# --------------------------------------------------------------------------

#: Binary operators: token kind -> (precedence, node kind, operator).  The
#: logic and temporal levels are rtamt's (its ANTLR grammar's alternative
#: order); arithmetic has the usual two levels.
_BINARY: dict[str, tuple[int, str, str]] = {
    "TIMES": (26, "arith", "*"), "DIVIDE": (26, "arith", "/"),
    "PLUS": (24, "arith", "+"), "MINUS": (24, "arith", "-"),
    "LT": (22, "compare", "<"), "LE": (22, "compare", "<="), "GT": (22, "compare", ">"),
    "GE": (22, "compare", ">="), "EQ": (22, "compare", "=="), "NEQ": (22, "compare", "!=="),
    "UNTIL": (12, "temporal", "until"), "UNLESS": (11, "temporal", "unless"),
    "SINCE": (10, "temporal", "since"),
    "AND": (9, "logic", "and"), "OR": (8, "logic", "or"), "IMPLIES": (7, "logic", "implies"),
    "IFF": (6, "logic", "iff"), "XOR": (5, "logic", "xor"),
}

#: Prefix operators: token kind -> (precedence of the operand, operator).
_PREFIX: dict[str, tuple[int, str]] = {
    "NOT": (21, "not"), "ALWAYS": (20, "always"), "EVENTUALLY": (19, "eventually"),
    "HISTORICALLY": (18, "historically"), "ONCE": (17, "once"), "PREV": (16, "prev"),
    "NEXT": (15, "next"), "S_PREV": (14, "s_prev"), "S_NEXT": (13, "s_next"),
}
#: Prefix operators that take a time interval.
_TIMED = frozenset({"ALWAYS", "EVENTUALLY", "HISTORICALLY", "ONCE", "UNTIL", "UNLESS", "SINCE"})
#: Functions written ``f(e)`` (``pow(e, e)``): token kind -> (operator, node kind).
_CALLS = {"ABS": ("abs", "arith"), "SQRT": ("sqrt", "arith"), "EXP": ("exp", "arith"),
          "POW": ("pow", "arith"), "RISE": ("rise", "temporal"), "FALL": ("fall", "temporal")}
#: Binds tighter than ``*``: the operand of a unary minus.
_UNARY_MINUS = 27
_STRONG = {"s_prev": "prev", "s_next": "next"}
#: Tokens an operand can start with.
_OPERAND_START = frozenset({"LPAREN", "NAME", "INT", "REAL", "MINUS", *_PREFIX, *_CALLS})


def parse_formula(text: str) -> tuple[Node, tuple[str, ...]]:
    """The tree of one STL formula and the sorted names it reads."""
    tokens = tokenize(text)
    _check_tokens(text, tokens)
    parser = _Parser(text, tokens)
    root = parser.formula()
    names = tuple(sorted({node.name for node in walk(root) if isinstance(node, Var)}))
    return root, names


class _Parser:
    """Precedence climbing over the tokens of one formula."""

    def __init__(self, text: str, tokens: list[Token]):
        self.text = text
        self.tokens = tokens
        self.i = 0

    # -- helpers -------------------------------------------------------------

    @property
    def token(self) -> Token:
        return self.tokens[self.i]

    def advance(self) -> Token:
        token = self.tokens[self.i]
        self.i += 1
        return token

    def fail(self, token: Token, problem: str, hint: str) -> NoReturn:
        raise syntax_error(self.text, token.line, token.column, problem, hint)

    def expect(self, kind: str, what: str, blame_before: bool = True) -> Token:
        if self.token.kind != kind:
            self.unexpected(f"expected {what}", blame_before)
        return self.advance()

    def unexpected(self, expected: str = "", blame_before: bool = True) -> NoReturn:
        """The error at the current token, blamed on a reserved word used as a
        name where that is the likely cause."""
        token = self.token
        before = self.tokens[self.i - 1] if self.i and blame_before else None
        if token.kind == "EOF":
            missing = re.fullmatch(r"expected `(.)`", expected)
            problem = (f"missing '{missing.group(1)}' at '<EOF>'" if missing
                       else "the property ends here")
            self.fail(token, problem,
                      "the property ends too early: an operand or a `)` is missing")
        if token.kind == "BOOL":
            self.fail(token, f"`{token.text}` is not a formula",
                      "there are no Boolean literals; write a comparison, e.g. `x > 0`")
        if token.kind == "GT" and before is not None and before.kind == "LE" \
                and before.end == token.start:
            self.fail(before, "`<=>` is not an operator", "write iff as `iff` or `<->`")
        if before is not None and before.text in NAME_LIKE and before.kind != "NAME":
            self.fail(before, f"`{before.text}` is read as an operator",
                      RESERVED_HINT.format(before.text))
        if token.kind in _BINARY and token.text not in NAME_LIKE:
            self.fail(token, f"an operand is missing before `{token.text}`", DEFAULT_HINT)
        if token.text.isalpha() and token.kind not in ("NAME", "INT", "REAL"):
            self.fail(token, f"unexpected `{token.text}`" + (f", {expected}" if expected else ""),
                      RESERVED_HINT.format(token.text))
        self.fail(token, f"unexpected `{token.text}`" + (f", {expected}" if expected else ""),
                  DEFAULT_HINT)

    # -- the grammar ---------------------------------------------------------

    def formula(self) -> Node:
        node = self.expression(0)
        if self.token.kind != "EOF":
            token = self.token
            if token.kind in ("RPAREN", "RBRACK", "COMMA", "COLON"):
                self.unexpected()
            self.fail(token, f"unexpected `{token.text}` after a complete formula",
                      "an operator (`and`, `or`, ...) is probably missing between two parts")
        return node

    def expression(self, min_precedence: int) -> Node:
        left = self.primary()
        while True:
            token = self.token
            entry = _BINARY.get(token.kind)
            if entry is None or entry[0] < min_precedence:
                return left
            precedence, kind, op = entry
            self.advance()
            bounds = self.interval(token) if token.kind in _TIMED else None
            right = self.expression(precedence + 1)
            left = self.binary(token, kind, op, left, right, bounds)

    def binary(self, token: Token, kind: str, op: str, left: Node, right: Node,
               bounds: Bounds | None) -> Node:
        if kind == "arith":
            return Arith(op, (left, right))
        if kind == "compare":
            return Compare(op, left, right)
        if kind == "logic":
            return Logic(op, left, right)
        if op == "unless":
            if bounds is None:
                self.fail(token, "`unless` without a time interval",
                          "`unless` needs a time interval: write `(p unless[0:T] q)`, "
                          "or `(always(p) or (p until q))` for an unbounded one")
            # rtamt's reading: always[0:b] p, or p until[a:b] q
            return Logic("or", Temporal("always", (left,), Bounds(Fraction(0), bounds.hi)),
                         Temporal("until", (left, right), bounds))
        return Temporal(op, (left, right), bounds)

    def primary(self) -> Node:
        token = self.token
        kind = token.kind
        if kind == "LPAREN":
            self.advance()
            node = self.expression(0)
            self.expect("RPAREN", "`)`")
            return node
        if kind == "NAME":
            self.advance()
            return Var(token.text)
        if kind in ("INT", "REAL"):
            self.advance()
            return Const(float(token.text))
        if kind == "MINUS":
            return self.negation()
        if kind in _PREFIX:
            return self.prefix()
        if kind in _CALLS:
            return self.call()
        self.unexpected()

    def negation(self) -> Node:
        self.advance()
        if self.token.kind in ("INT", "REAL"):  # a negative literal, as rtamt reads it
            return Const(-float(self.advance().text))
        if self.token.kind == "MINUS":
            operand = self.negation()
            if isinstance(operand, Const):
                return Const(-operand.value)
        else:
            operand = self.expression(_UNARY_MINUS)
        return Arith("*", (Const(-1.0), operand))

    def prefix(self) -> Node:
        token = self.advance()
        precedence, op = _PREFIX[token.kind]
        if op in _STRONG:
            self.fail(token, f"`{token.text}` (strong {_STRONG[op]}) is not supported",
                      f"use `{_STRONG[op]}`; at the end of the trace it gives +inf "
                      f"instead of -inf")
        bounds = self.interval(token) if token.kind in _TIMED else None
        if self.token.kind not in _OPERAND_START and token.text.isalpha():
            self.fail(token, f"`{token.text}` is read as an operator",
                      RESERVED_HINT.format(token.text))
        operand = self.expression(precedence)
        if op == "not":
            return Not(operand)
        return Temporal(op, (operand,), bounds)

    def call(self) -> Node:
        token = self.advance()
        op, kind = _CALLS[token.kind]
        self.expect("LPAREN", f"`(` after `{token.text}`")
        args = [self.expression(0)]
        if op == "pow":
            self.expect("COMMA", "`,` between the two arguments of `pow`")
            args.append(self.expression(0))
        self.expect("RPAREN", "`)`")
        if kind == "arith":
            return Arith(op, tuple(args))
        return Temporal(op, tuple(args))

    def interval(self, operator: Token) -> Bounds | None:
        """``[lo unit? (:|,) hi unit?]`` after ``operator``, in seconds, or None."""
        if self.token.kind != "LBRACK":
            return None
        bracket = self.advance()
        parts = [self.interval_time()]
        if self.token.kind not in ("COLON", "COMMA"):
            self.unexpected("expected `:` or `,` between the bounds", blame_before=False)
        self.advance()
        parts.append(self.interval_time())
        self.expect("RBRACK", "`]`", blame_before=False)
        return self.bounds(bracket, parts)

    def interval_time(self) -> tuple[Token, Fraction, str]:
        """One bound: its first token, its value as written, its unit ("" for none)."""
        first = self.token
        sign = 1
        while self.token.kind == "MINUS":
            self.advance()
            sign = -sign
        number = self.token
        if number.kind == "NAME":
            self.fail(number, f"the time bound `{number.text}` is a name",
                      "time bounds must be numeric literals (seconds, or with s/ms/us/ns)")
        if number.kind not in ("INT", "REAL"):
            self.unexpected("expected a time bound", blame_before=False)
        self.advance()
        try:
            value = Fraction(Decimal(number.text.replace("_", ""))) * sign
        except (InvalidOperation, ValueError, ArithmeticError):
            self.fail(number, f"cannot read the time bound `{number.text}`",
                      "write time bounds as decimal numbers")
        unit = ""
        if self.token.kind == "UNIT":
            unit = self.advance().text
        return first, value, unit

    def bounds(self, bracket: Token, parts: list[tuple[Token, Fraction, str]]) -> Bounds:
        (_, lo, lo_unit), (_, hi, hi_unit) = parts
        for unit in (lo_unit, hi_unit):
            if unit and unit not in UNIT_NS:
                self.fail(bracket, f"there is no `{unit}` time unit at run time", UNITS_HINT)
        if lo_unit and not hi_unit:
            self.fail(bracket, "a unit on the lower time bound only",
                      "give both bounds a unit or neither (`[0s:1]` is ambiguous)")
        lo_unit, hi_unit = lo_unit or hi_unit or "s", hi_unit or "s"
        lo_s = lo * UNIT_NS[lo_unit] / 10 ** 9
        hi_s = hi * UNIT_NS[hi_unit] / 10 ** 9
        written = self.text[bracket.start:self.tokens[self.i - 1].end]
        if lo_s < 0:
            self.fail(bracket, f"the time interval `{written}` starts before 0",
                      "bounds must satisfy 0 <= lower <= upper")
        if hi_s < lo_s:
            self.fail(bracket, f"the time interval `{written}` is empty",
                      "write bounds as [lower:upper] with lower <= upper")
        for value in (lo_s, hi_s):
            try:
                _decimal_text(value)
            except PropertyError:
                self.fail(bracket, f"the time bound {value} s has no exact decimal form",
                          "write bounds in seconds or ms/us/ns")
        return Bounds(lo_s, hi_s)


# --------------------------------------------------------------------------
# Token checks: the constructs refused with a specific hint
# --------------------------------------------------------------------------

def _check_tokens(text: str, tokens: list[Token]) -> None:
    """Refuse, at the first offending token, what the syntax does not take
    although it lexes: assignments, specification files, bad numbers and names."""
    for index, token in enumerate(tokens):
        previous = tokens[index - 1] if index else None

        def fail(problem: str, hint: str, at: Token = token) -> NoReturn:
            raise syntax_error(text, at.line, at.column, problem, hint)

        kind = token.kind
        if kind == "ASSIGN":
            if previous is not None and previous.text == "!" and previous.end == token.start:
                fail("`!=` is not an rtamt operator", "rtamt writes not-equal as `!==`")
            fail("`=` is an assignment in rtamt", "compare with `==`; a property is a "
                 "single formula")
        elif kind in ("FILE", "SEMICOLON"):
            fail(f"`{token.text}` belongs to an rtamt specification file",
                 "write a single STL formula, without declarations, assignments or `;`")
        elif kind in ("INT", "REAL"):
            _check_number(token, fail)
        elif kind == "NAME":
            _check_name(token.text, fail)


def _check_number(token: Token, fail) -> None:
    try:
        value = float(token.text)
    except ValueError:
        fail(f"cannot read the number `{token.text}`", "write it in decimal")
    if not math.isfinite(value):
        fail(f"the number `{token.text}` overflows to {value}", "use a finite number")


def _check_name(name: str, fail) -> None:
    if "." in name or "/" in name:
        fail(f"`{name}` is read as one name",
             "field access is not supported and `/` needs spaces around it "
             "(`x / y`); use plain signal names")
    if name == "time":
        fail("`time` is reserved by rtamt for time stamps", "rename the signal (e.g. `t_s`)")
