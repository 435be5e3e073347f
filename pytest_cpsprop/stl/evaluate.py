"""Judging traces: the numpy engine, and rtamt for what it does not cover.

Why this module exists: a falsification run judges thousands of simulated
traces against one property, so the evaluation is compiled once per property
and sampling period (``Property.compile`` returns an ``Evaluator``) into a
tree of whole-trace numpy operations (``kernels``), with rtamt's
discrete-time offline robustness reproduced value for value.  Operators
outside that fragment (``/ sqrt exp pow next rise fall``) are left to rtamt
itself, through the same ``Evaluator``.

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
* Time bounds are in seconds and become sample counts; a bound that is not a
  multiple of the period is refused, never rounded (see ``time_units``).
* Bounds beyond the end of the trace simply give truncated (possibly empty)
  windows as above; they are not an error.

NaN robustness: rtamt's ``iff``/``xor`` of two infinite robustness values of
the same sign give NaN, and Python's ``min``/``max`` then treat NaN depending
on argument order.  The numpy engine reproduces the element-wise operators
exactly; if a NaN reaches a temporal operator it hands that one trace to rtamt
(logged at debug level) rather than imitate the order dependence.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any, TypeAlias

from pytest_cpsprop.errors import TraceError

from .ast import Arith, Compare, Const, Logic, Node, Not, Temporal, Var
from .kernels import (
    SampleBounds,
    _always,
    _eventually,
    _historically,
    _once,
    _since,
    _until,
)

if TYPE_CHECKING:  # pragma: no cover - typing only, keeps numpy out of import time
    import numpy as np

    from .property import Property

# The package's one logger, under the name it had as a single module: log
# filters (and the tests) name it.
log = logging.getLogger("pytest_cpsprop.stl")

#: Signal name -> samples, as the compiled program reads a trace.
Columns: TypeAlias = "dict[str, np.ndarray]"
#: A compiled (sub)formula: ``(columns, n) -> robustness at every sample``.
Program: TypeAlias = "Callable[[Columns, int], np.ndarray]"

# --------------------------------------------------------------------------
# What the numpy engine evaluates itself (everything else goes to rtamt)
# --------------------------------------------------------------------------

#: numpy function of each native arithmetic operator, by name so numpy is
#: imported only when a property is compiled.
_ARITH_FUNCS = {"+": "add", "-": "subtract", "*": "multiply", "abs": "abs"}
#: kernels of the native temporal operators (``prev`` is a shift, built inline)
_WINDOW_KERNELS = {"always": _always, "eventually": _eventually,
                   "once": _once, "historically": _historically}
_PAIR_KERNELS = {"until": _until, "since": _since}

#: Operators the numpy engine evaluates itself.
ARITH_NATIVE = frozenset(_ARITH_FUNCS)
TEMPORAL_NATIVE = frozenset({*_WINDOW_KERNELS, *_PAIR_KERNELS, "prev"})
# rtamt also knows / sqrt exp pow (Arith) and next rise fall (Temporal);
# those are left to rtamt.


def _native(node: Node) -> bool:
    if isinstance(node, Arith):
        return node.op in ARITH_NATIVE
    if isinstance(node, Temporal):
        return node.op in TEMPORAL_NATIVE
    return True


# --------------------------------------------------------------------------
# Compiling the tree into numpy operations
# --------------------------------------------------------------------------

class _NanReached(Exception):
    """A NaN robustness value reached a temporal operator (see docstring)."""


def _build(node: Node, samples: dict[int, tuple[int, int]]) -> Program:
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
        return _build_pair(_compare_fns()[node.op], kids)
    if isinstance(node, Not):
        (arg,) = kids
        return lambda cols, n: -arg(cols, n)
    if isinstance(node, Logic):
        return _build_pair(_logic_fns()[node.op], kids)
    if isinstance(node, Temporal):
        return _build_temporal(node, kids, samples.get(id(node)))
    raise TypeError(f"not an STL node: {node!r}")


#: an element-wise operator on robustness arrays
_Binary: TypeAlias = "Callable[[np.ndarray, np.ndarray], np.ndarray]"


def _build_pair(fn: _Binary, kids: list[Program]) -> Program:
    left, right = kids
    return lambda cols, n: fn(left(cols, n), right(cols, n))


def _build_arith(op: str, kids: list[Program]) -> Program:
    import numpy as np

    fn = getattr(np, _ARITH_FUNCS[op])
    if len(kids) == 1:  # abs
        (arg,) = kids
        return lambda cols, n: fn(arg(cols, n))
    return _build_pair(fn, kids)


def _py_min(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise Python ``min(a, b)``: ``b`` only if ``b < a`` (this is
    what decides NaN and -0.0 cases in rtamt)."""
    import numpy as np
    return np.where(b < a, b, a)


def _py_max(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import numpy as np
    return np.where(b > a, b, a)


# Operator tables built on first use, so numpy stays unimported until then.
@functools.lru_cache(maxsize=1)
def _compare_fns() -> dict[str, _Binary]:
    import numpy as np
    return {
        "<": lambda a, b: b - a,
        "<=": lambda a, b: b - a,
        ">": lambda a, b: a - b,
        ">=": lambda a, b: a - b,
        "==": lambda a, b: -np.abs(a - b),
        "!==": lambda a, b: np.abs(a - b),
    }


@functools.lru_cache(maxsize=1)
def _logic_fns() -> dict[str, _Binary]:
    import numpy as np
    return {
        "and": _py_min,
        "or": _py_max,
        "implies": lambda a, b: _py_max(-a, b),
        # inf - inf is NaN here exactly as in rtamt (robustness() silences
        # numpy's warning about it).
        "iff": lambda a, b: -np.abs(a - b),
        "xor": lambda a, b: np.abs(a - b),
    }


def _build_temporal(node: Temporal, kids: list[Program], bounds: SampleBounds) -> Program:
    import numpy as np

    op = node.op
    if op == "prev":
        (arg,) = kids
        return lambda cols, n: np.concatenate(([np.inf], arg(cols, n)[:-1]))
    if op in _PAIR_KERNELS:
        left, right = kids
        pair = _PAIR_KERNELS[op]
        return lambda cols, n: pair(_no_nan(left(cols, n)), _no_nan(right(cols, n)), bounds)
    (arg,) = kids
    window = _WINDOW_KERNELS[op]
    return lambda cols, n: window(_no_nan(arg(cols, n)), bounds)


def _no_nan(values: np.ndarray) -> np.ndarray:
    import numpy as np
    if np.isnan(values).any():
        raise _NanReached()
    return values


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

    def robustness(self, trace: Mapping[str, np.ndarray | Sequence[float]]) -> np.ndarray:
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

    def _columns(self, trace: Mapping[str, np.ndarray | Sequence[float]]) -> tuple[Columns, int]:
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
        n = self._length(cols, trace)
        for name, col in cols.items():
            self._check_finite(name, col)
        return cols, n

    def _length(self, cols: Columns,
                trace: Mapping[str, np.ndarray | Sequence[float]]) -> int:
        """The common number of samples N >= 1 of the signals read."""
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
        return n

    def _column(self, name: str, values: np.ndarray | Sequence[float]) -> np.ndarray:
        import numpy as np
        try:
            col = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TraceError(f"signal {name!r} is not numeric: {exc}") from None
        if col.ndim != 1:
            raise TraceError(f"signal {name!r} must be one-dimensional, got shape {col.shape}")
        return col

    def _check_finite(self, name: str, col: np.ndarray) -> None:
        import numpy as np
        bad = ~np.isfinite(col)
        if bad.any():
            k = int(np.argmax(bad))
            raise TraceError(
                f"signal {name!r} is {col[k]} at sample {k} (t = {k * self.period:g} s); "
                f"the property {self.property.text!r} cannot judge a non-finite value")

    # -- rtamt -------------------------------------------------------------

    def _rtamt(self, cols: Columns, n: int) -> np.ndarray:
        import numpy as np

        handle = self.property._rtamt
        dataset = {"time": [k * self.period for k in range(n)]}
        for name, col in cols.items():
            dataset[name] = col.tolist()  # fresh lists: rtamt extends them in place
        with handle.lock:
            spec = handle.spec(self.property.text, self.property.identifiers)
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


def _rtamt_single_sample(spec: Any, dataset: dict[str, list[float]]) -> list[float]:
    """rtamt's evaluate() crashes on one sample (it checks the spacing of
    consecutive time stamps and there are none); run its visitor directly."""
    interpreter = spec.offline_interpreter
    if not spec.set_ast_flag:
        interpreter.set_ast(spec.ast)
        spec.set_ast_flag = True
    interpreter.set_variable_to_ast_from_dataset(dataset)
    interpreter.ast.offline_results["time"] = dataset["time"]
    return interpreter.visitAst(interpreter.ast, 1)[-1]
