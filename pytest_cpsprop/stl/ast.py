"""The formula tree of an STL property, and its printer back to rtamt syntax.

Why this module exists: the plugin inspects a property (the names it reads,
its horizon) and rewrites it (``Property.bounded``) without rtamt, whose own
AST is mutable, untyped and tied to its parser.  So every property is turned,
once, into this small immutable tree; the numpy engine compiles it and
``to_text`` prints it back for rtamt.

The tree (``Property.root``) is made of ``Var``, ``Const``, ``Arith``
(``+ - * / abs sqrt exp pow``), ``Compare``, ``Not``, ``Logic``
(``and or implies iff xor``) and ``Temporal`` (``always eventually until
once historically since prev next rise fall``, with ``Bounds`` in seconds or
None).  The numpy engine covers all of it except ``/ sqrt exp pow next rise
fall``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction

from pytest_cpsprop.errors import PropertyError

LOGIC_OPS = ("and", "or", "implies", "iff", "xor")
COMPARE_OPS = ("<", "<=", ">", ">=", "==", "!==")
FUTURE_OPS = frozenset({"always", "eventually", "until"})
PAST_OPS = frozenset({"once", "historically", "since"})
#: Arith operators written as a call with one argument, ``abs(x)``.
UNARY_ARITH = frozenset({"abs", "sqrt", "exp"})


class Node:
    """Base of the immutable formula tree."""

    def children(self) -> tuple[Node, ...]:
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


def walk(node: Node) -> Iterator[Node]:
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
    """rtamt syntax for ``node``, which our parser and rtamt's read back as
    the same tree: every compound is parenthesised (rtamt's parser rejects
    some unparenthesised arithmetic as ambiguous, and misreads ``a - b + c``),
    and so is a prefix operator on the left of arithmetic or a comparison."""
    if isinstance(node, Var):
        return node.name
    if isinstance(node, Const):
        return _const_text(node.value)
    if isinstance(node, Arith):
        return _arith_text(node)
    if isinstance(node, Compare):
        return f"({_left_text(node.left)} {node.op} {to_text(node.right)})"
    if isinstance(node, Logic):
        return f"({to_text(node.left)} {node.op} {to_text(node.right)})"
    if isinstance(node, Not):
        return f"not({to_text(node.arg)})"
    if isinstance(node, Temporal):
        return _temporal_text(node)
    raise TypeError(f"not an STL node: {node!r}")


#: Unary temporal operators written before their operand (rise and fall are
#: written as calls).
_PREFIX_TEMPORAL = frozenset({"always", "eventually", "once", "historically", "prev", "next"})


def _left_text(node: Node) -> str:
    """The left operand of arithmetic or a comparison.  A prefix operator
    takes the arithmetic and comparisons that follow it (``prev(a) - b`` is
    ``prev(a - b)``, in rtamt and here), so one there gets parentheses."""
    text = to_text(node)
    if isinstance(node, Not) or (isinstance(node, Temporal) and node.op in _PREFIX_TEMPORAL):
        return f"({text})"
    return text


def _const_text(value: float) -> str:
    text = repr(float(value))
    # A negative literal right after an operator is what rtamt finds
    # ambiguous, so it always gets its own parentheses.
    return f"({text})" if text.startswith("-") else text


def _arith_text(node: Arith) -> str:
    args = [to_text(a) for a in node.args]
    if node.op in UNARY_ARITH:
        return f"{node.op}({args[0]})"
    if node.op == "pow":
        return f"pow({args[0]}, {args[1]})"
    return f"({_left_text(node.args[0])} {node.op} {args[1]})"


def _temporal_text(node: Temporal) -> str:
    bounds = node.bounds.text() if node.bounds is not None else ""
    if len(node.args) == 2:
        return f"({to_text(node.args[0])} {node.op}{bounds} {to_text(node.args[1])})"
    return f"{node.op}{bounds}({to_text(node.args[0])})"
