"""Judging traces: the numpy engine, and rtamt where it is asked for.

Why this module exists: a falsification run judges thousands of simulated
traces against one property, so the evaluation is compiled once per property
and sampling period (``Property.compile`` returns an ``Evaluator``) into a
tree of whole-trace numpy operations (``kernels``).  The numpy engine
evaluates every operator of the syntax; rtamt, when installed, is the
optional reference (``backend="rtamt"``), handed the same tree with the same
sound ``iff``/``xor`` (``rtamt_bridge.rtamt_text``).

Semantics (discrete-time, offline; rtamt 0.4.10's except where marked)
---------------------------------------------------------------------
Sample ``k`` is at time ``k * period``; robustness is returned at every
sample.

* ``a < b`` and ``a <= b`` give ``b - a``; ``a > b`` and ``a >= b`` give
  ``a - b`` (strict and non-strict are the same); ``a == b`` gives
  ``-|a - b|``; ``a !== b`` gives ``|a - b|``.
* ``not`` negates; ``and``/``or`` are min/max; ``a implies b`` is
  ``max(-a, b)``.
* **Not rtamt's:** ``a iff b`` is ``(a implies b) and (b implies a)``, that
  is ``min(max(-a, b), max(-b, a))``, and ``a xor b`` is ``not (a iff b)``.
  Their sign is always the Boolean meaning, and they are never NaN.  (rtamt's
  ``-|a - b|`` and ``|a - b|`` say "violated" when both operands hold by
  different margins, and give NaN for two infinities of the same sign.)
* Future operators see a truncated window at the end of the trace:
  ``always[a:b] p`` at ``k`` is the min of ``p`` over samples
  ``k+a .. min(k+b, N-1)``, and ``+inf`` when that is empty (``eventually``:
  max and ``-inf``).  Unbounded ones reach to the last sample.
* Past operators see a truncated window at the start: ``once[a:b] p`` at ``k``
  is the max over ``max(k-b, 0) .. k-a``, ``-inf`` when empty
  (``historically``: min and ``+inf``).
* ``prev p`` is ``+inf`` at sample 0, ``next p`` is ``+inf`` at the last
  sample; ``rise p`` is ``min(p[k], -p[k-1])`` and ``fall p`` is
  ``min(p[k-1], -p[k])``, with ``p[-1]`` taken as ``-inf`` (rise) and
  ``+inf`` (fall).
* ``p until[a:b] q`` at ``k`` is
  ``max over t in [k+a, k+b], t < N, of min(q[t], min(p[k..t-1]))``:
  the left operand must hold from ``k`` up to but excluding ``t`` (at ``t=k``
  it is not needed at all); ``-inf`` when no ``t`` is left.  Unbounded
  ``until`` takes every ``t >= k``.  ``since`` is the mirror image:
  ``max over t in [k-b, k-a], t >= 0, of min(q[t], min(p[t+1..k]))``.
  (Breach and stlrom take the left operand on ``[t, t']``, closed.)
* Arithmetic is IEEE arithmetic (``+ - * / abs sqrt exp pow``), except that
  a value that is not a number is an error, never a robustness: **not
  rtamt's:** a division by zero, the square root of a negative number,
  ``inf - inf`` (arithmetic on the robustness of formulas whose windows are
  empty) and the like raise ``PropertyError`` naming the sub-formula, the
  sample and the operands.  Overflow gives ``inf``, as in Python.
* Time bounds are in seconds and become sample counts; a bound that is not a
  multiple of the period is refused, never rounded (see ``time_units``).
* Bounds beyond the end of the trace simply give truncated (possibly empty)
  windows as above; they are not an error.

So robustness is a number or ``+-inf`` (an empty window), never NaN.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any, TypeAlias

from pytest_cpsprop.errors import PropertyError, TraceError

from .ast import Arith, Compare, Const, Logic, Node, Not, Temporal, Var, to_text
from .kernels import (
    SampleBounds,
    _always,
    _eventually,
    _historically,
    _once,
    _since,
    _until,
)
from .rtamt_bridge import nan_node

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

#: numpy function of each arithmetic operator, by name so numpy is imported
#: only when a property is compiled.
_ARITH_FUNCS = {"+": "add", "-": "subtract", "*": "multiply", "/": "divide",
                "abs": "abs", "sqrt": "sqrt", "exp": "exp", "pow": "power"}
#: kernels of the window temporal operators (prev, next, rise, fall are built inline)
_WINDOW_KERNELS = {"always": _always, "eventually": _eventually,
                   "once": _once, "historically": _historically}
_PAIR_KERNELS = {"until": _until, "since": _since}


# --------------------------------------------------------------------------
# Compiling the tree into numpy operations
# --------------------------------------------------------------------------

class _Undefined(Exception):
    """A sub-formula has no value at a sample (NaN, a division by zero)."""

    def __init__(self, node: Node, sample: int, operands: list[float], what: str):
        super().__init__(what)
        self.node, self.sample, self.operands, self.what = node, sample, operands, what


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
        return _checked(node, getattr(np, _ARITH_FUNCS[node.op]), kids)
    if isinstance(node, Compare):
        return _checked(node, _compare_fns()[node.op], kids)
    if isinstance(node, Not):
        (arg,) = kids
        return lambda cols, n: -arg(cols, n)
    if isinstance(node, Logic):
        fn = _logic_fns()[node.op]
        left, right = kids
        return lambda cols, n: fn(left(cols, n), right(cols, n))
    if isinstance(node, Temporal):
        return _build_temporal(node, kids, samples.get(id(node)))
    raise TypeError(f"not an STL node: {node!r}")


def _checked(node: Node, fn: Callable[..., np.ndarray], kids: list[Program]) -> Program:
    """An arithmetic or comparison node: ``fn`` of its operands, and an
    ``_Undefined`` where that is not a number (or divides by zero)."""
    import numpy as np

    divides = isinstance(node, Arith) and node.op == "/"

    def run(cols: Columns, n: int) -> np.ndarray:
        args = [kid(cols, n) for kid in kids]
        if divides and not args[1].all():
            k = int(np.argmin(args[1] != 0))
            raise _Undefined(node, k, [float(a[k]) for a in args], "divides by zero")
        out = fn(*args)
        bad = np.isnan(out)
        if bad.any():
            k = int(np.argmax(bad))
            raise _Undefined(node, k, [float(a[k]) for a in args], "is not a number")
        return out

    return run


def _py_min(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise Python ``min(a, b)``: ``b`` only if ``b < a`` (what rtamt
    computes, down to the sign of a zero)."""
    import numpy as np
    return np.where(b < a, b, a)


def _py_max(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import numpy as np
    return np.where(b > a, b, a)


#: an element-wise operator on robustness arrays
_Binary: TypeAlias = "Callable[[np.ndarray, np.ndarray], np.ndarray]"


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


def _iff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(a implies b) and (b implies a)``, computed as rtamt computes that text."""
    return _py_min(_py_max(-a, b), _py_max(-b, a))


@functools.lru_cache(maxsize=1)
def _logic_fns() -> dict[str, _Binary]:
    return {
        "and": _py_min,
        "or": _py_max,
        "implies": lambda a, b: _py_max(-a, b),
        "iff": _iff,
        "xor": lambda a, b: -_iff(a, b),
    }


def _build_temporal(node: Temporal, kids: list[Program], bounds: SampleBounds) -> Program:
    import numpy as np

    op = node.op
    if op in _PAIR_KERNELS:
        left, right = kids
        pair = _PAIR_KERNELS[op]
        return lambda cols, n: pair(left(cols, n), right(cols, n), bounds)
    (arg,) = kids
    if op in _WINDOW_KERNELS:
        window = _WINDOW_KERNELS[op]
        return lambda cols, n: window(arg(cols, n), bounds)
    if op == "prev":
        return lambda cols, n: np.concatenate(([np.inf], arg(cols, n)[:-1]))
    if op == "next":
        return lambda cols, n: np.concatenate((arg(cols, n)[1:], [np.inf]))
    if op == "rise":
        def rise(cols: Columns, n: int) -> np.ndarray:
            p = arg(cols, n)
            return _py_min(-np.concatenate(([-np.inf], p[:-1])), p)
        return rise
    if op == "fall":
        def fall(cols: Columns, n: int) -> np.ndarray:
            p = arg(cols, n)
            return _py_min(np.concatenate(([np.inf], p[:-1])), -p)
        return fall
    raise TypeError(f"not an STL temporal operator: {op!r}")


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
        """Robustness at every sample ``0 .. N-1`` (sample ``k`` at ``k*period``):
        a number or +-inf, never NaN."""
        import numpy as np

        cols, n = self._columns(trace)
        if self._program is None:
            return self._rtamt(cols, n)
        try:
            # inf - inf, overflow to inf, a division by zero: checked by the
            # program itself, and a warning would be an error under -W error.
            with np.errstate(all="ignore"):
                return np.asarray(self._program(cols, n), dtype=float).copy()
        except _Undefined as undefined:
            raise self._undefined(undefined) from None

    def _undefined(self, u: _Undefined) -> PropertyError:
        node = u.node
        shown = ", ".join(f"{v:g}" for v in u.operands)
        name = getattr(node, "op", "")
        return PropertyError(
            f"property {self.property.text!r}: the sub-formula `{to_text(node)}` {u.what} "
            f"at sample {u.sample} (t = {u.sample * self.period:g} s), where `{name}` gets "
            f"{shown}; robustness must be a number. (Arithmetic on the robustness of a "
            f"formula meets +-inf where a window is empty, e.g. prev at sample 0.)")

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
            spec = handle.spec(self.property.root, self.property.identifiers)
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
            undefined = nan_node(spec)
        if undefined is not None:
            raise PropertyError(
                f"property {self.property.text!r}: rtamt computes the sub-formula "
                f"`{to_text(undefined)}` as NaN; robustness must be a number. (Arithmetic "
                f"on the robustness of a formula meets +-inf where a window is empty.)")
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
