"""The numpy kernels of the temporal operators: whole-trace, O(N) or O(N log N).

Why this module exists: rtamt's offline evaluator walks Python lists sample
by sample, and its bounded operators are O(N*w) -- that dominated the run
time of a falsification.  These functions compute the same windows with a
few vectorised passes over the whole trace, independent of the window width,
and only with min and max, so every value is bit-identical to rtamt's.  They
know nothing of formulas: each maps robustness arrays (and bounds in
samples) to a robustness array; ``evaluate`` wires them into a property.

``bounds`` is ``(lo, hi)`` in samples, or None for an unbounded operator;
the windows are truncated at the ends of the trace exactly as rtamt's are
(see the semantics in ``evaluate``).  numpy is imported inside each kernel,
when a trace is judged, never when the module loads.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeAlias

if TYPE_CHECKING:  # pragma: no cover - typing only, keeps numpy out of import time
    import numpy as np

#: Bounds of one operator in samples, or None when it is unbounded.
SampleBounds: TypeAlias = "tuple[int, int] | None"


def _sliding(z: np.ndarray, width: int, ufunc: np.ufunc, pad: float) -> np.ndarray:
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


def _future_window(x: np.ndarray, lo: int, hi: int, ufunc: np.ufunc, pad: float) -> np.ndarray:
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


def _always(x: np.ndarray, bounds: SampleBounds) -> np.ndarray:
    import numpy as np
    if bounds is None:
        return np.minimum.accumulate(x[::-1])[::-1]
    return _future_window(x, bounds[0], bounds[1], np.minimum, np.inf)


def _eventually(x: np.ndarray, bounds: SampleBounds) -> np.ndarray:
    import numpy as np
    if bounds is None:
        return np.maximum.accumulate(x[::-1])[::-1]
    return _future_window(x, bounds[0], bounds[1], np.maximum, -np.inf)


# Past operators are future operators on the reversed trace: a window
# [k-b, k-a] becomes [k'+a, k'+b] with k' = N-1-k.
def _historically(x: np.ndarray, bounds: SampleBounds) -> np.ndarray:
    return _always(x[::-1], bounds)[::-1]


def _once(x: np.ndarray, bounds: SampleBounds) -> np.ndarray:
    return _eventually(x[::-1], bounds)[::-1]


def _since(left: np.ndarray, right: np.ndarray, bounds: SampleBounds) -> np.ndarray:
    return _until(left[::-1], right[::-1], bounds)[::-1]


def _until(left: np.ndarray, right: np.ndarray, bounds: SampleBounds) -> np.ndarray:
    """rtamt's (timed) until; see the semantics in ``evaluate``.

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


def _clamp_scan(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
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


def _until_unbounded(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    import numpy as np
    return _clamp_scan(right, np.maximum(left, right))


def _until_window(left: np.ndarray, right: np.ndarray, width: int) -> np.ndarray:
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
    p_flat = np.full(size, np.inf)
    q_flat = np.full(size, -np.inf)
    p_flat[:n], q_flat[:n] = left, right
    p, q = p_flat.reshape(-1, width), q_flat.reshape(-1, width)

    within = _clamp_scan(q, np.maximum(p, q))
    rest_of_block = np.minimum.accumulate(p[:, ::-1], axis=1)[:, ::-1]
    left_before = np.concatenate(
        (np.full((p.shape[0], 1), np.inf), np.minimum.accumulate(p, axis=1)[:, :-1]), axis=1)
    prefix_until = np.maximum.accumulate(np.minimum(q, left_before), axis=1)
    next_row = np.concatenate((prefix_until[1:], np.full((1, width), -np.inf)))
    out = np.maximum(within, np.minimum(rest_of_block, next_row))
    return out.ravel()[:n]
