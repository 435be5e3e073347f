"""``Property``: one parsed STL property, what the plugin asks of it, and
its compilation into an ``Evaluator``.

Why this module exists: the rest of the plugin never handles rtamt or the
numpy engine directly.  It holds a ``Property`` and asks it for the names it
reads, its horizon, a copy bounded to a test's duration, the body of an
outermost ``always`` (for the oracle), and an evaluator for a sampling
period, which picks the backend: ``"auto"`` and ``"numpy"`` are the numpy
engine (it evaluates every operator), ``"rtamt"`` is rtamt where it imports
(a ``PropertyError`` saying what to install where it does not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from fractions import Fraction

from pytest_cpsprop.errors import PropertyError
from pytest_cpsprop.extras import BACKENDS

from .ast import (
    FUTURE_OPS,
    Arith,
    Bounds,
    Compare,
    Logic,
    Node,
    Not,
    Temporal,
    Var,
    _decimal_text,
    to_text,
    walk,
)
from .evaluate import Evaluator, _build
from .rtamt_bridge import _load_rtamt, _RtamtHandle
from .time_units import _exact_period, _sample_bounds, _seconds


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

    def bounded(self, duration: float) -> Property:
        """A copy where every unbounded always/eventually/until gets
        ``[0, duration]``; its text is rtamt syntax for the new tree.

        On a trace no longer than ``duration`` the copy has exactly the
        verdicts of the original (windows are cut at the end of the trace
        anyway).  A float duration is snapped like a period, so
        ``30 * 0.1`` means 3 s.
        """
        upper = _bound_for(duration)
        root = _bound_tree(self.root, Bounds(Fraction(0), upper))
        if root == self.root:
            return self
        return Property(text=to_text(root), identifiers=self.identifiers, root=root)

    def to_text(self) -> str:
        return to_text(self.root)

    def always_body(self) -> Property | None:
        """The body of an outermost ``always`` as a Property (the oracle uses
        its signal to locate the first violation), or None."""
        root = self.root
        if not (isinstance(root, Temporal) and root.op == "always"):
            return None
        body = root.args[0]
        names = tuple(sorted({n.name for n in walk(body) if isinstance(n, Var)}))
        return Property(text=to_text(body), identifiers=names, root=body)

    def unsupported(self) -> Node | None:
        """The first node the numpy engine cannot evaluate: None, since it
        evaluates every operator of the syntax (kept for callers of the
        time when it did not)."""
        return None

    def compile(self, period: float, backend: str = "auto") -> Evaluator:
        """An evaluator for traces sampled every ``period`` seconds.

        ``backend``: ``"auto"`` or ``"numpy"``, the numpy engine; ``"rtamt"``,
        rtamt (a ``PropertyError`` saying why and what to install where
        rtamt cannot be imported).
        """
        if backend not in BACKENDS:
            raise PropertyError(f"backend must be 'auto', 'numpy' or 'rtamt', got {backend!r}")
        exact = _exact_period(period)
        samples = _sample_bounds(self.root, exact)  # rejects non-multiples for every backend
        if backend == "rtamt":
            _load_rtamt()
            return Evaluator(self, period, exact, "rtamt", "backend='rtamt' was requested", None)
        program = _build(self.root, samples)
        return Evaluator(self, period, exact, "numpy", None, program)


def _horizon(node: Node, period: float) -> float:
    below = max((_horizon(c, period) for c in node.children()), default=0.0)
    if isinstance(node, Temporal):
        if node.op in FUTURE_OPS:
            return math.inf if node.bounds is None else below + float(node.bounds.hi)
        if node.op == "next":
            return below + period
    return below


def _bound_for(duration: float) -> Fraction:
    """``duration`` as the exact upper bound ``bounded()`` writes into the text."""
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
    return upper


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
