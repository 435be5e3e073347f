"""Physical reduction: smaller models you can trust, and a measure of how far.

Falsifying a property on a surrogate is only worth something if the surrogate
is close to the full model on the signals the property reads. In practice
people build those surrogates by hand -- drop the motor dynamics, lump a
flexible arm into a spring, keep a few nodes of a mesh -- and then cannot say
how far the result is from what it replaces. This module gives the standard,
exact-where-possible reductions as small numpy functions, so a stand-in can be
derived from the full model instead of guessed, plus a comparison of traces
that states the remaining difference in numbers:

``condense`` / ``Condensed``
    Static condensation of a linear system ``K U = F`` onto kept ("interface",
    p) unknowns, eliminating the internal ones (i)::

        K~ = Kpp - Kpi Kii^-1 Kip        F~ = Fp - Kpi Kii^-1 Fi
        U_i = Kii^-1 (F_i - Kip U_p)

    Exact: solving the condensed system gives the same U_p as the full solve.
``AffineCondensation``
    The same for ``K(mu) = sum_q theta_q(mu) K_q``, ``F(mu) = sum_f phi_f(mu) F_f``
    with an offline/online split (static condensation reduced basis element
    style). The Schur complement of a sum is not the sum of the Schur
    complements, so the cheap online stage is exact only when the internal block
    does not vary with mu; otherwise one solve of size |i| per mu is needed.
    Both are behind one API; which one applies is read off the terms.
``SymmetricPencil``
    Solves ``(A + s E) x = b`` for any scalar s from one offline generalised
    eigendecomposition: an operator with one parameter in a symmetric term
    is stepped with matrix products instead of a solve per value.
``StateSpace`` / ``residualize``
    Singular perturbation of ``x' = A x + B u, y = C x + D u``: fast states are
    frozen at their quasi-steady value (x2' = 0). The DC gain is preserved
    exactly; the response is close when the fast states really are fast.
``linearize``
    Central-difference Jacobians of a nonlinear plant at an operating point,
    so the path nonlinear plant -> linear model -> residualized model is short.
``compare_traces`` / ``FidelityReport``
    Per-signal error of a candidate trace against a reference trace.

Every matrix inverse in the formulas is applied as an LU solve
(``numpy.linalg.solve``), never formed, and every solve is checked: a singular
or numerically singular block is a :class:`ReductionError` that names the
block and its indices, because "Singular matrix" from deep inside LAPACK does
not tell a user which unknowns they forgot to keep.

numpy is imported at module top: this module is imported only by users'
conftests and examples, never by the plugin when pytest loads it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import ReductionError

__all__ = [
    "AffineCondensation",
    "Condensed",
    "FidelityReport",
    "Response",
    "SignalFidelity",
    "StateSpace",
    "SymmetricPencil",
    "compare_traces",
    "condense",
    "expm",
    "linearize",
    "residualize",
]

#: Default limit on the condition number of a block that is solved with. Past
#: it, a solve keeps fewer than about 4 significant digits in double precision,
#: which for a surrogate is a wrong model, not a slightly noisy one.
DEFAULT_MAX_COND = 1e12


# ---------------------------------------------------------------------------
# checked solves and index bookkeeping
# ---------------------------------------------------------------------------

def _describe_indices(idx: Sequence[int] | np.ndarray,
                      names: Sequence[str] | None = None) -> str:
    """Short printable list of indices (or their names) for an error message."""
    items = [repr(names[i]) if names is not None else str(int(i)) for i in idx]
    if len(items) > 12:  # a 5000-dof block would drown the message
        items = [*items[:6], "...", *items[-3:], f"({len(idx)} in all)"]
    return "[" + ", ".join(items) + "]"


def _probe(n: int) -> np.ndarray:
    """A fixed pseudo-random vector, used to estimate ||A^-1|| for free.

    Fixed seed so that whether a block is refused does not change between runs.
    """
    return np.random.default_rng(20240607).standard_normal(n)


def _cond_lower_bound(A: np.ndarray, rhs: np.ndarray, X: np.ndarray) -> float:
    """A lower bound on the 2-norm condition number of ``A`` from a finished solve.

    ``||A e_j|| <= ||A||`` for every column j, and ``||A^-1 b|| / ||b|| <= ||A^-1||``
    for every right-hand side b already solved for, so the product of the largest
    of each is <= cond(A). A bound (never an over-estimate) means a block is only
    refused when it provably is that ill-conditioned; the random probe column
    makes the bound tight to within a modest factor in practice.
    """
    a_norm = float(np.max(np.linalg.norm(A, axis=0)))
    b_norms = np.linalg.norm(rhs, axis=0)
    x_norms = np.linalg.norm(X, axis=0)
    used = b_norms > 0
    if not np.any(used):
        return 0.0
    return a_norm * float(np.max(x_norms[used] / b_norms[used]))


def _solve_checked(A: np.ndarray, B: np.ndarray, block: str, hint: str,
                   max_cond: float = DEFAULT_MAX_COND) -> np.ndarray:
    """Return ``A^-1 B`` (B 2-D) by one LU factorization with several right-hand sides.

    Raises :class:`ReductionError` naming ``block`` when ``A`` is singular (LU
    meets a zero pivot), numerically singular (condition number provably above
    ``max_cond``), or the result is not finite. ``hint`` says what to do.
    """
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, B.shape[1]))
    if not np.all(np.isfinite(A)):
        raise ReductionError(f"{block} holds NaN or inf")
    rhs = np.column_stack([B, _probe(n)])
    try:
        X = np.linalg.solve(A, rhs)
    except np.linalg.LinAlgError as exc:
        raise ReductionError(f"{block} is singular (LU met a zero pivot); {hint}") from exc
    if not np.all(np.isfinite(X)):
        raise ReductionError(f"{block} is singular (the solve overflowed); {hint}")
    cond = _cond_lower_bound(A, rhs, X)
    if cond > max_cond:
        raise ReductionError(
            f"{block} is singular to working precision: its condition number is at "
            f"least {cond:.1e} (limit max_cond={max_cond:.0e}); {hint}")
    return X[:, :-1]


def _split_indices(keep, n: int, names: Sequence[str] | None = None,
                   what: str = "unknown") -> tuple[np.ndarray, np.ndarray]:
    """Kept indices in the order given, and the rest in ascending order.

    ``keep`` is a sequence of integer indices, of names (when ``names`` is
    given), or a boolean mask of length n.
    """
    if isinstance(keep, (str, int, np.integer)):
        keep = [keep]
    keep = list(keep.tolist() if isinstance(keep, np.ndarray) else keep)
    if keep and all(isinstance(k, (bool, np.bool_)) for k in keep):
        if len(keep) != n:
            raise ReductionError(f"a boolean keep mask must have length {n}, got {len(keep)}")
        keep = [i for i, k in enumerate(keep) if k]
    idx: list[int] = []
    for k in keep:
        if isinstance(k, str):
            if names is None or k not in names:
                raise ReductionError(
                    f"cannot keep {k!r}: no {what} has that name"
                    + (f" (names: {', '.join(names)})" if names else ""))
            idx.append(list(names).index(k))
        elif isinstance(k, (int, np.integer)) and 0 <= int(k) < n:
            idx.append(int(k))
        else:
            raise ReductionError(
                f"cannot keep {k!r}: the {n} {what}s have indices 0 to {n - 1}")
    if not idx:
        raise ReductionError("keep at least one unknown; nothing would be left to solve for")
    if len(set(idx)) != len(idx):
        dup = sorted({i for i in idx if idx.count(i) > 1})
        raise ReductionError(f"{what}s listed twice in keep: {_describe_indices(dup, names)}")
    kept = np.array(idx, dtype=int)
    rest = np.setdiff1d(np.arange(n), kept)
    return kept, rest


def _square(K, what: str) -> np.ndarray:
    K = np.asarray(K, dtype=float)
    if K.ndim != 2 or K.shape[0] != K.shape[1]:
        raise ReductionError(f"{what} must be a square matrix, got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ReductionError(f"{what} holds NaN or inf")
    return K


def _load(F, n: int, what: str) -> np.ndarray:
    F = np.asarray(F, dtype=float)
    if F.ndim not in (1, 2) or F.shape[0] != n:
        raise ReductionError(
            f"{what} must have shape ({n},) or ({n}, m) to match the matrix, got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ReductionError(f"{what} holds NaN or inf")
    return F


def _as_2d(F: np.ndarray) -> np.ndarray:
    """A load as columns: (n,) -> (n, 1); (n, m) unchanged (also when n = 0)."""
    return F[:, None] if F.ndim == 1 else F


# ---------------------------------------------------------------------------
# static condensation
# ---------------------------------------------------------------------------

class Condensed:
    """A linear system condensed onto kept unknowns.

    Attributes
    ----------
    K : (p, p) array
        Condensed operator ``K~ = Kpp - Kpi Kii^-1 Kip``, rows and columns in
        the order of ``keep``.
    F : (p,) or (p, m) array, or None
        Condensed load ``F~ = Fp - Kpi Kii^-1 Fi`` (None when no load was given).
    keep, internal : int arrays
        Original indices of the kept unknowns (order as given) and of the
        eliminated ones (ascending).
    n : int
        Size of the full system.

    ``K~ U_p = F~`` has exactly the kept part of the full solution as its
    solution, and :meth:`recover` gives the rest from it.
    """

    def __init__(self, K: np.ndarray, F: np.ndarray | None, keep: np.ndarray,
                 internal: np.ndarray, n: int,
                 recover: Callable[[np.ndarray], np.ndarray]) -> None:
        self.K = K
        self.F = F
        self.keep = keep
        self.internal = internal
        self.n = n
        self._recover = recover

    def __repr__(self) -> str:
        return (f"<Condensed {self.n} -> {len(self.keep)} unknowns, "
                f"{len(self.internal)} eliminated>")

    def _check_kept(self, u_kept) -> np.ndarray:
        u = np.asarray(u_kept, dtype=float)
        if u.ndim not in (1, 2) or u.shape[0] != len(self.keep):
            raise ReductionError(
                f"kept unknowns must have {len(self.keep)} rows (one per kept index), "
                f"got shape {u.shape}")
        return u

    def recover(self, u_kept) -> np.ndarray:
        """Internal unknowns from kept ones: ``U_i = Kii^-1 (F_i - Kip U_p)``.

        Uses the solves done at condensation time, so this is a matrix-vector
        product, not a new factorization. With no load, ``F_i`` is taken as 0.
        """
        return self._recover(self._check_kept(u_kept))

    def expand(self, u_kept) -> np.ndarray:
        """The full vector, in the original order, from the kept unknowns."""
        u = self._check_kept(u_kept)
        inner = self._recover(u)
        full = np.empty((self.n, *inner.shape[1:]))
        full[self.keep] = u
        full[self.internal] = inner
        return full

    def solve_kept(self) -> np.ndarray:
        """Solve ``K~ U_p = F~`` (one LU of size p)."""
        if self.F is None:
            raise ReductionError("this condensation was made without a load F; "
                                 "pass F to condense to solve it")
        rhs = _as_2d(self.F)
        u = _solve_checked(self.K, rhs, f"condensed operator K~ (kept indices "
                           f"{_describe_indices(self.keep)})",
                           "the kept unknowns are not determined: the full system is "
                           "singular or unsupported")
        return u.reshape(self.F.shape)

    def solve(self) -> np.ndarray:
        """The full solution in original order, computed through the condensed system."""
        return self.expand(self.solve_kept())


def _is_symmetric(K: np.ndarray) -> bool:
    return bool(np.array_equal(K, K.T))


def _internal_block(internal: np.ndarray) -> str:
    return f"internal block Kii (indices {_describe_indices(internal)})"


_KII_HINT = ("the eliminated unknowns are not determined by the kept ones (a "
             "floating part, a missing support or a zero-stiffness mode among them); "
             "keep at least one index of that part, or fix the model")


def _condense_blocks(Kpp, Kpi, Kip, Kii, Fp, Fi, keep, internal, n, *,
                     symmetric: bool, max_cond: float) -> Condensed:
    """Condense given blocks with one LU of Kii and |p| + m right-hand sides."""
    rhs = Kip if Fi is None else np.column_stack([Kip, _as_2d(Fi)])
    sol = _solve_checked(Kii, rhs, _internal_block(internal), _KII_HINT, max_cond)
    X = sol[:, :len(keep)]                       # Kii^-1 Kip
    Kt = Kpp - Kpi @ X
    if symmetric:
        # The exact Schur complement of a symmetric K is symmetric; round-off is
        # not. Symmetrizing lets callers use a Cholesky on K~ downstream.
        Kt = 0.5 * (Kt + Kt.T)
    if Fi is None:
        Ft = None
        Z = None
    else:
        Z = sol[:, len(keep):].reshape(Fi.shape)  # Kii^-1 Fi
        Ft = Fp - (Kpi @ _as_2d(Z)).reshape(Fp.shape)

    def recover(u: np.ndarray) -> np.ndarray:
        inner = -(X @ u)
        return inner if Z is None else _add_load(inner, Z)

    return Condensed(Kt, Ft, keep, internal, n, recover)


def _add_load(inner: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """``Z + inner`` when the kept unknowns and the load have the same load cases."""
    if inner.shape != Z.shape:
        raise ReductionError(
            f"the kept unknowns have shape {inner.shape[1:] or '(vector)'} per row but "
            f"the load has {Z.shape[1:] or '(vector)'}; give one column per load case, "
            f"as in F")
    return Z + inner


def condense(K, F, keep, *, max_cond: float = DEFAULT_MAX_COND) -> Condensed:
    """Statically condense ``K U = F`` onto the unknowns ``keep``.

    With p = ``keep`` and i = the others::

        K~ = Kpp - Kpi Kii^-1 Kip,   F~ = Fp - Kpi Kii^-1 Fi,
        U_i = Kii^-1 (F_i - Kip U_p).

    ``F`` may be None (operator only), a vector of length n, or an n x m array
    of m load cases. ``keep`` is a sequence of indices (the condensed system
    uses that order) or a boolean mask.

    Cost: one LU factorization of Kii, O(|i|^3), with |p| + m right-hand sides,
    O(|i|^2 (|p| + m)), then O(|p|^2 |i|) for the product.

    Raises :class:`ReductionError` when Kii is singular or has a condition
    number provably above ``max_cond``, naming its indices.
    """
    K = _square(K, "K")
    n = K.shape[0]
    keep_idx, internal = _split_indices(keep, n)
    F = None if F is None else _load(F, n, "F")
    p, i = keep_idx, internal
    return _condense_blocks(
        K[np.ix_(p, p)], K[np.ix_(p, i)], K[np.ix_(i, p)], K[np.ix_(i, i)],
        None if F is None else F[p], None if F is None else F[i],
        keep_idx, internal, n, symmetric=_is_symmetric(K), max_cond=max_cond)


# ---------------------------------------------------------------------------
# parametric (affine) condensation
# ---------------------------------------------------------------------------

EXACT = "exact"
GENERAL = "general"


class AffineCondensation:
    """Condensation of ``K(mu) = sum_q theta_q K_q``, ``F(mu) = sum_f phi_f F_f``.

    Built once (offline) from the parameter-independent matrices ``K_terms``
    and loads ``F_terms``; :meth:`evaluate` takes the coefficients
    ``theta = (theta_q(mu))`` and ``phi = (phi_f(mu))`` of one parameter value
    and returns a :class:`Condensed` equal to ``condense(K(mu), F(mu), keep)``.

    Which online stage is possible depends on which terms touch the internal
    block (``Kii_q != 0``):

    ``path == "exact"`` -- exactly one term r touches Kii, so
        ``Kii(mu) = theta_r(mu) M`` with M fixed (the usual SCRBE case: the
        bubble/internal stiffness is parameter-independent and has theta_r = 1,
        parameters enter through ports and couplings). Offline, one LU of M
        gives ``Y_s = M^-1 Kip_s`` and ``Z_f = M^-1 Fi_f`` and the products
        ``S_qs = Kpi_q Y_s``, ``G_qf = Kpi_q Z_f``. Online::

            K~ = sum_q theta_q Kpp_q - (1/theta_r) sum_qs theta_q theta_s S_qs
            F~ = sum_f phi_f Fp_f   - (1/theta_r) sum_qf theta_q phi_f G_qf

        which is exact, costs O(Q^2 |p|^2 + Q Q_F |p| m) and involves no array
        of size |i| and no solve. Recovery costs O(Q |i| |p|) per kept vector,
        again without a solve.

    ``path == "general"`` -- several terms touch Kii. The Schur complement of
        a sum is not the sum of Schur complements, so no exact |i|-free online
        stage exists. Offline the blocks of every term are extracted; online
        ``Kii(mu)``, ``Kip(mu)``, ... are assembled (O(Q n^2)) and one LU of size
        |i| with |p| + m right-hand sides is done: O(|i|^3 + |i|^2 (|p| + m)).
        Exact too, just not cheap in |i|.

    The class cannot see whether a coefficient is constant -- coefficients only
    arrive online -- so if several parameter-independent matrices touch the
    internal block, sum them into one term (coefficient 1) to get the exact path.

    ``internal_terms`` lets the user state which terms touch Kii instead of
    detecting structurally nonzero blocks; every other term's Kii block must
    then be negligible (below 1e-12 of the declared ones, it is dropped) or a
    :class:`ReductionError` is raised. ``method`` forces ``"exact"`` (error if
    impossible) or ``"general"``; ``"auto"`` picks exact when it applies.
    """

    def __init__(self, K_terms: Sequence, keep, F_terms: Sequence = (), *,
                 internal_terms: Sequence[int] | None = None, method: str = "auto",
                 max_cond: float = DEFAULT_MAX_COND) -> None:
        if method not in ("auto", EXACT, GENERAL):
            raise ReductionError(f"method must be 'auto', 'exact' or 'general', got {method!r}")
        Ks = [_square(Kq, f"K_terms[{q}]") for q, Kq in enumerate(K_terms)]
        if not Ks:
            raise ReductionError("K_terms is empty: give at least one matrix")
        n = Ks[0].shape[0]
        for q, Kq in enumerate(Ks):
            if Kq.shape != (n, n):
                raise ReductionError(f"K_terms[{q}] has shape {Kq.shape}, K_terms[0] has {(n, n)}")
        Fs = [_load(Ff, n, f"F_terms[{f}]") for f, Ff in enumerate(F_terms)]
        if Fs and any(Ff.shape != Fs[0].shape for Ff in Fs):
            raise ReductionError(f"F_terms have different shapes: {[Ff.shape for Ff in Fs]}")
        self.n = n
        self.n_terms = len(Ks)
        self.n_loads = len(Fs)
        self.keep, self.internal = _split_indices(keep, n)
        self.max_cond = max_cond
        self._symmetric = all(_is_symmetric(Kq) for Kq in Ks)
        # the trailing shape of a load: () for vectors, (m,) for m load cases;
        # () also when there is no load (it is then never used)
        self._load_shape: tuple[int, ...] = Fs[0].shape[1:] if Fs else ()
        self.internal_terms = self._touching_terms(Ks, internal_terms)
        exact_possible = len(self.internal_terms) <= 1
        if method == EXACT and not exact_possible:
            raise ReductionError(
                f"the exact offline path needs the internal block to be one fixed matrix "
                f"times a coefficient, but terms {list(self.internal_terms)} all touch "
                f"{_internal_block(self.internal)}; sum them into one term if their "
                f"coefficients are constant, or use method='general'")
        self.path = EXACT if (exact_possible and method != GENERAL) else GENERAL
        if self.path == EXACT:
            self._offline_exact(Ks, Fs)
        else:
            self._offline_general(Ks, Fs)

    def __repr__(self) -> str:
        return (f"<AffineCondensation {self.n} -> {len(self.keep)} unknowns, "
                f"{self.n_terms} terms, path={self.path!r}>")

    # -- offline ------------------------------------------------------------
    def _touching_terms(self, Ks: list[np.ndarray],
                        declared: Sequence[int] | None) -> tuple[int, ...]:
        i = self.internal
        blocks = [Kq[np.ix_(i, i)] for Kq in Ks]
        if declared is None:
            # Structural zeros: an assembled term either puts entries in the
            # internal block or does not, so an exact test is the right one.
            return tuple(q for q, b in enumerate(blocks) if np.any(b != 0))
        declared = tuple(sorted({int(q) for q in declared}))
        bad = [q for q in declared if not 0 <= q < len(Ks)]
        if bad:
            raise ReductionError(f"internal_terms {bad} are not term indices (0..{len(Ks) - 1})")
        scale = max([float(np.max(np.abs(blocks[q]), initial=0.0)) for q in declared],
                    default=0.0)
        for q, b in enumerate(blocks):
            if q not in declared and np.max(np.abs(b), initial=0.0) > 1e-12 * scale:
                raise ReductionError(
                    f"term {q} is not in internal_terms {list(declared)} but its part of "
                    f"{_internal_block(self.internal)} is not negligible "
                    f"(max |entry| {np.max(np.abs(b)):.3e}); add it to internal_terms")
        return declared

    def _offline_exact(self, Ks: list[np.ndarray], Fs: list[np.ndarray]) -> None:
        p, i = self.keep, self.internal
        self._kpp = np.stack([Kq[np.ix_(p, p)] for Kq in Ks])           # (Q, p, p)
        self._fp = np.stack([Ff[p] for Ff in Fs]) if Fs else None       # (QF, p[, m])
        # No term touching Kii is fine only when nothing is eliminated (|i| = 0);
        # otherwise Kii(mu) is zero for every mu.
        if len(i) and not self.internal_terms:
            raise ReductionError(f"{_internal_block(i)} is singular: it is zero in every "
                                 f"term; {_KII_HINT}")
        self._r = self.internal_terms[0] if self.internal_terms else None
        # Only terms with a nonzero coupling block contribute to the products;
        # skipping the others keeps the offline tensors small.
        self._left = np.array([q for q, Kq in enumerate(Ks) if np.any(Kq[np.ix_(p, i)] != 0)],
                              dtype=int)
        self._right = np.array([q for q, Kq in enumerate(Ks) if np.any(Kq[np.ix_(i, p)] != 0)],
                               dtype=int)
        fi = [_as_2d(Ff[i]) for Ff in Fs]
        rhs_parts = [Ks[s][np.ix_(i, p)] for s in self._right] + fi
        if self._r is not None and len(i) and rhs_parts:   # _r is set whenever len(i)
            M = Ks[self._r][np.ix_(i, i)]
            sol = _solve_checked(M, np.column_stack(rhs_parts),
                                 _internal_block(i) + f" of term {self._r}",
                                 _KII_HINT, self.max_cond)
        else:
            sol = np.zeros((len(i), 0))
        np_, m = len(p), (fi[0].shape[1] if fi else 0)
        nr = len(self._right)
        Y = sol[:, :nr * np_].reshape(len(i), nr, np_).transpose(1, 0, 2)  # (Qr, i, p)
        Z = sol[:, nr * np_:].reshape(len(i), len(Fs), m).transpose(1, 0, 2)  # (QF, i, m)
        kpi = np.stack([Ks[q][np.ix_(p, i)] for q in self._left]) if len(self._left) \
            else np.zeros((0, np_, len(i)))
        self._Y, self._Z = Y, Z
        S = np.einsum("qai,sib->qsab", kpi, Y)                            # (Ql, Qr, p, p)
        G = np.einsum("qai,fim->qfam", kpi, Z)                            # (Ql, QF, p, m)
        # The online stage is a handful of vector-matrix products on these
        # flattened tensors: at a few terms and tens of kept unknowns it costs
        # microseconds, where einsum's set-up alone would dominate.
        nl = len(self._left)
        self._kpp_flat = self._kpp.reshape(len(Ks), np_ * np_)
        self._S_flat = S.reshape(nl * nr, np_ * np_)
        self._G_flat = G.reshape(nl * len(Fs), np_ * m)
        self._fp_flat = None if self._fp is None else self._fp.reshape(len(Fs), -1)
        self._Z_flat = Z.reshape(len(Fs), len(i) * m)

    def _offline_general(self, Ks: list[np.ndarray], Fs: list[np.ndarray]) -> None:
        p, i = self.keep, self.internal
        self._blocks = {
            name: np.stack([Kq[np.ix_(rows, cols)] for Kq in Ks])
            for name, rows, cols in (("pp", p, p), ("pi", p, i), ("ip", i, p), ("ii", i, i))
        }
        self._fp = np.stack([Ff[p] for Ff in Fs]) if Fs else None
        self._fi = np.stack([Ff[i] for Ff in Fs]) if Fs else None

    # -- online -------------------------------------------------------------
    def _coefficients(self, theta, phi) -> tuple[np.ndarray, np.ndarray]:
        theta = np.asarray(theta, dtype=float).reshape(-1)
        phi = np.asarray(phi if phi is not None else (), dtype=float).reshape(-1)
        if theta.shape != (self.n_terms,):
            raise ReductionError(f"theta must have {self.n_terms} coefficients (one per "
                                 f"K term), got {theta.shape[0]}")
        if phi.shape != (self.n_loads,):
            raise ReductionError(f"phi must have {self.n_loads} coefficients (one per "
                                 f"F term), got {phi.shape[0]}")
        # the methods, not np.all(np.isfinite(...)): this runs once per
        # parameter value, often per time step, and the wrappers cost more
        # than the check
        if not (np.isfinite(theta).all() and np.isfinite(phi).all()):
            raise ReductionError("theta and phi must be finite")
        return theta, phi

    def evaluate(self, theta, phi=None) -> Condensed:
        """The condensation at one parameter value, from its coefficients.

        ``theta[q]`` multiplies ``K_terms[q]`` and ``phi[f]`` multiplies
        ``F_terms[f]``. The result equals ``condense(K(mu), F(mu), keep)``.
        """
        theta, phi = self._coefficients(theta, phi)
        if self.path == EXACT:
            return self._online_exact(theta, phi)
        return self._online_general(theta, phi)

    def _online_exact(self, theta: np.ndarray, phi: np.ndarray) -> Condensed:
        i, np_ = self.internal, len(self.keep)
        s = 1.0
        if self._r is not None:
            s = float(theta[self._r])
            if s == 0.0:
                raise ReductionError(
                    f"{_internal_block(i)} is singular at this parameter: it is "
                    f"theta[{self._r}] * Kii_{self._r} and theta[{self._r}] = 0")
        tl, tr = theta[self._left], theta[self._right]
        Kt = (theta @ self._kpp_flat - np.outer(tl, tr).ravel() @ self._S_flat / s
              ).reshape(np_, np_)
        if self._symmetric:
            Kt = 0.5 * (Kt + Kt.T)
        Ft = None
        fp = self._fp_flat
        if fp is not None:
            Ft = (phi @ fp - np.outer(tl, phi).ravel() @ self._G_flat / s
                  ).reshape((np_, *self._load_shape))
        Y, Z = self._Y, self._Z_flat

        def recover(u: np.ndarray) -> np.ndarray:
            # U_i = (1/s) (sum_f phi_f Z_f - sum_s theta_s Y_s U_p): no solve.
            inner = -np.tensordot(tr, Y, axes=1) @ u / s if len(tr) \
                else np.zeros((len(i), *u.shape[1:]))
            if fp is None:
                return inner
            return _add_load(inner, (phi @ Z / s).reshape((len(i), *self._load_shape)))

        return Condensed(Kt, Ft, self.keep, i, self.n, recover)

    def _online_general(self, theta: np.ndarray, phi: np.ndarray) -> Condensed:
        b = {k: np.tensordot(theta, v, axes=1) for k, v in self._blocks.items()}
        Fp = None if self._fp is None else np.tensordot(phi, self._fp, axes=1)
        Fi = None if self._fi is None else np.tensordot(phi, self._fi, axes=1)
        return _condense_blocks(b["pp"], b["pi"], b["ip"], b["ii"], Fp, Fi,
                                self.keep, self.internal, self.n,
                                symmetric=self._symmetric, max_cond=self.max_cond)


# ---------------------------------------------------------------------------
# one-parameter symmetric operators
# ---------------------------------------------------------------------------

class SymmetricPencil:
    """Solves ``(A + s E) x = b`` for many values of the scalar ``s``, with no solve.

    Why: an operator that moves with one parameter through a fixed symmetric
    term -- a convection coefficient on a few faces, a spring rate -- is
    refactored for every value in a time loop, and at small sizes the solve's
    fixed cost is most of a step. With A symmetric positive definite and E
    symmetric, the pair is diagonalised at once (the generalised symmetric
    eigenproblem): ``V^T A V = I`` and ``V^T E V = diag(mu)``, so::

        (A + s E)^-1 = V diag(1 / (1 + s mu)) V^T

    exactly, for every s. Offline: the Cholesky factor A = L L^T, the
    eigenvectors Q of ``L^-1 E L^-T`` and ``V = L^-T Q``. Online: two
    matrix-vector products and a scaling of size n. Its rounding is that of a
    backward-stable solve with A (about cond(A) eps relative); A's condition
    number is checked offline against ``max_cond``.

    ``s`` must keep ``A + s E`` positive definite (all ``1 + s mu > 0``):
    ``low < s < high``; outside, :meth:`solve` raises :class:`ReductionError`.
    """

    def __init__(self, A, E, *, max_cond: float = DEFAULT_MAX_COND) -> None:
        A, E = _symmetric(A, "A"), _symmetric(E, "E")
        if A.shape != E.shape:
            raise ReductionError(f"A has shape {A.shape} but E has {E.shape}")
        try:
            L = np.linalg.cholesky(A)
        except np.linalg.LinAlgError as exc:
            raise ReductionError("A is not positive definite (Cholesky failed)") from exc
        scale = np.linalg.eigvalsh(A)
        if scale[0] * max_cond < scale[-1]:
            raise ReductionError(f"A is ill-conditioned: condition number "
                                 f"{scale[-1] / scale[0]:.1e} > max_cond={max_cond:.0e}")
        L_inv = np.linalg.solve(L, np.eye(len(A)))
        M = L_inv @ E @ L_inv.T
        mu, Q = np.linalg.eigh(0.5 * (M + M.T))
        # E of low rank (a parameter on a few unknowns) has exact zeros there,
        # which eigh returns as rounding of either sign: they are zeros
        mu[np.abs(mu) <= len(A) * np.finfo(float).eps * np.max(np.abs(mu), initial=0.0)] = 0.0
        self.n = len(A)
        self.mu = mu
        self.V = L_inv.T @ Q
        self.Vt = np.ascontiguousarray(self.V.T)
        top, bottom = float(mu[-1]), float(mu[0])
        self.low = -1.0 / top if top > 0.0 else -math.inf
        self.high = -1.0 / bottom if bottom < 0.0 else math.inf

    def __repr__(self) -> str:
        return f"<SymmetricPencil n={self.n}, s in ({self.low:.3g}, {self.high:.3g})>"

    def project(self, b) -> np.ndarray:
        """``V^T b``: a right-hand side (or a matrix of them) in the pencil's
        coordinates, to prepare the fixed parts of a load offline."""
        return self.Vt @ np.asarray(b, dtype=float)

    def solve_projected(self, s: float, y: np.ndarray) -> np.ndarray:
        """``x`` with ``(A + s E) x = b``, given ``y = V^T b`` (:meth:`project`)."""
        if not self.low < s < self.high:
            raise ReductionError(f"A + s E is not positive definite at s = {s!r} "
                                 f"(it is for {self.low:.6g} < s < {self.high:.6g})")
        return self.V @ (y / (1.0 + s * self.mu))

    def solve(self, s: float, b) -> np.ndarray:
        """``x`` with ``(A + s E) x = b``."""
        return self.solve_projected(s, self.project(b))


def _symmetric(M, what: str) -> np.ndarray:
    """``M`` as a symmetric matrix: symmetric to rounding, then made exactly so."""
    M = _square(M, what)
    gap = float(np.max(np.abs(M - M.T), initial=0.0))
    if gap > 1e-12 * float(np.max(np.abs(M), initial=0.0)):
        raise ReductionError(f"{what} is not symmetric (largest |{what} - {what}^T| {gap:.3e})")
    return 0.5 * (M + M.T)


# ---------------------------------------------------------------------------
# matrix exponential
# ---------------------------------------------------------------------------

def _pade_coefficients(q: int) -> list[float]:
    """Coefficients c_k of the diagonal [q/q] Padé approximant of e^x.

    ``c_k = (2q - k)! q! / ((2q)! k! (q - k)!)``; numerator sum c_k x^k,
    denominator sum c_k (-x)^k.
    """
    f = math.factorial
    return [f(2 * q - k) * f(q) / (f(2 * q) * f(k) * f(q - k)) for k in range(q + 1)]


_PADE6 = _pade_coefficients(6)


def expm(M) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a [6/6] Padé approximant.

    ``e^M = (e^(M / 2^s))^(2^s)`` with s the smallest integer making
    ``||M / 2^s||_inf <= 1/2``. For such X the [6/6] approximant
    ``r(X) = D(X)^-1 N(X)`` equals ``e^(X + E)`` with
    ``||E|| <= 2^-9 (6!)^2 / (12! 13!) ||X|| ~ 3.4e-16 ||X||`` -- a backward error
    at the level of rounding (Golub & Van Loan, Matrix Computations, 11.3).
    The squarings can amplify rounding when ||M|| is large; for the
    ``dt * A`` of a sampled system that is a handful of squarings.
    """
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ReductionError(f"expm needs a square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ReductionError("expm: the matrix holds NaN or inf")
    norm = float(np.linalg.norm(M, np.inf)) if M.size else 0.0
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    X = M / 2.0 ** s
    n = M.shape[0]
    # Even and odd powers are summed separately: N = even + odd, D = even - odd
    # share every matrix product.
    power = np.eye(n)
    even = _PADE6[0] * power
    odd = np.zeros((n, n))
    for k in range(1, 7):
        power = power @ X
        if k % 2:
            odd += _PADE6[k] * power
        else:
            even += _PADE6[k] * power
    R = np.linalg.solve(even - odd, even + odd)
    for _ in range(s):
        R = R @ R
    return R


# ---------------------------------------------------------------------------
# linear state-space models and residualization
# ---------------------------------------------------------------------------

def _names(given: Sequence[str], n: int, prefix: str, what: str) -> tuple[str, ...]:
    names = tuple(given) if given else tuple(f"{prefix}{k}" for k in range(n))
    if len(names) != n:
        raise ReductionError(f"{len(names)} {what} names given for {n} {what}s: {list(names)}")
    if len(set(names)) != n:
        raise ReductionError(f"{what} names are not unique: {list(names)}")
    return names


@dataclass(eq=False)  # arrays have no single truth value, so no field-wise ==
class StateSpace:
    """A linear time-invariant model ``x' = A x + B u``, ``y = C x + D u``.

    Shapes: A (n, n), B (n, m), C (p, n), D (p, m); D defaults to zero. Names
    default to ``x0.., u0.., y0..``; they survive reduction so a reduced model
    still says which physical states it kept.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray | None = None
    state_names: Sequence[str] = ()
    input_names: Sequence[str] = ()
    output_names: Sequence[str] = ()

    def __post_init__(self) -> None:
        self.A = _square(self.A, "A")
        n = self.A.shape[0]
        self.B = self._matrix(self.B, "B", n, None)
        self.C = self._matrix(self.C, "C", None, n)
        m, p = self.B.shape[1], self.C.shape[0]
        self.D = np.zeros((p, m)) if self.D is None else self._matrix(self.D, "D", p, m)
        self.state_names = _names(self.state_names, n, "x", "state")
        self.input_names = _names(self.input_names, m, "u", "input")
        self.output_names = _names(self.output_names, p, "y", "output")

    @staticmethod
    def _matrix(value, what: str, rows: int | None, cols: int | None) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        if a.ndim != 2 or (rows is not None and a.shape[0] != rows) \
                or (cols is not None and a.shape[1] != cols):
            want = f"({'*' if rows is None else rows}, {'*' if cols is None else cols})"
            raise ReductionError(f"{what} must have shape {want}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ReductionError(f"{what} holds NaN or inf")
        return a

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def poles(self) -> np.ndarray:
        """Eigenvalues of A."""
        return np.linalg.eigvals(self.A)

    def dc_gain(self) -> np.ndarray:
        """Steady-state gain ``G(0) = -C A^-1 B + D`` (p x m).

        A singular A (an integrator, a pole at 0) has no finite DC gain: that is
        a :class:`ReductionError`.
        """
        X = _solve_checked(self.A, self.B, "state matrix A",
                           "the model has a pole at 0 (an integrator), so its DC gain "
                           "is infinite")
        return -self.C @ X + self.D

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretization ``(Ad, Bd)`` for step ``dt``.

        ``expm(dt [[A, B], [0, 0]]) = [[Ad, Bd], [0, I]]``, i.e.
        ``Ad = e^(A dt)``, ``Bd = int_0^dt e^(A s) ds B``; exact for inputs held
        constant over each step, singular A included.
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise ReductionError(f"dt must be a positive number of seconds, got {dt!r}")
        n, m = self.n_states, self.n_inputs
        aug = np.zeros((n + m, n + m))
        aug[:n, :n] = self.A
        aug[:n, n:] = self.B
        E = expm(aug * dt)
        return E[:n, :n], E[:n, n:]

    def simulate(self, u, dt: float, x0=None) -> Response:
        """Response to samples ``u`` (N x m, or length N for one input) held over ``dt``.

        ``x[0] = x0`` (default 0), ``x[k+1] = Ad x[k] + Bd u[k]``,
        ``y[k] = C x[k] + D u[k]`` at ``t = k dt``: exact for a piecewise-constant
        input, whatever the stiffness, because the step is the matrix exponential.
        """
        u = np.asarray(u, dtype=float)
        if u.ndim == 1 and self.n_inputs == 1:
            u = u[:, None]
        if u.ndim != 2 or u.shape[1] != self.n_inputs:
            raise ReductionError(f"u must have shape (N, {self.n_inputs}), got {u.shape}")
        x = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (self.n_states,):
            raise ReductionError(f"x0 must have {self.n_states} entries, got {x.shape[0]}")
        Ad, Bd = self.discretize(dt)
        N = u.shape[0]
        xs = np.empty((N, self.n_states))
        for k in range(N):
            xs[k] = x
            x = Ad @ x + Bd @ u[k]
        D = self.D
        assert D is not None   # __post_init__ replaces None by zeros
        ys = xs @ self.C.T + u @ D.T
        return Response(t=np.arange(N) * dt, x=xs, y=ys,
                        state_names=tuple(self.state_names),
                        output_names=tuple(self.output_names))


@dataclass(eq=False)
class Response:
    """Sampled response of a :class:`StateSpace`: times, states and outputs."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def signals(self, states: bool = True) -> dict[str, np.ndarray]:
        """Outputs (and states) by name, the shape :func:`compare_traces` takes.

        An output that has the same name as a state is listed once, as the output.
        """
        out: dict[str, np.ndarray] = {}
        if states:
            out.update({s: self.x[:, k] for k, s in enumerate(self.state_names)})
        out.update({s: self.y[:, k] for k, s in enumerate(self.output_names)})
        return out


def residualize(sys: StateSpace, keep, *, check_fast: bool = True,
                max_cond: float = DEFAULT_MAX_COND) -> StateSpace:
    """Singular-perturbation reduction keeping states ``keep`` (names, indices or mask).

    With x1 kept and x2 the others, setting x2' = 0 gives
    ``x2 = -A22^-1 (A21 x1 + B2 u)`` and::

        Ar = A11 - A12 A22^-1 A21     Br = B1 - A12 A22^-1 B2
        Cr = C1  - C2  A22^-1 A21     Dr = D  - C2  A22^-1 B2

    (one LU of A22 with n1 + m right-hand sides). When A is invertible the DC
    gain is preserved exactly: ``-Cr Ar^-1 Br + Dr = -C A^-1 B + D``. Transients
    are close only when the dropped states are fast and stable compared with
    the kept ones; ``check_fast`` refuses a fast block with an eigenvalue of
    nonnegative real part, because freezing an unstable or marginal state at its
    "steady" value describes nothing the full model does.
    """
    kept, fast = _split_indices(keep, sys.n_states, sys.state_names, "state")
    names = sys.state_names
    A, B, C = sys.A, sys.B, sys.C
    A11, A12 = A[np.ix_(kept, kept)], A[np.ix_(kept, fast)]
    A21, A22 = A[np.ix_(fast, kept)], A[np.ix_(fast, fast)]
    block = f"fast block A22 (states {_describe_indices(fast, names)})"
    if check_fast and len(fast):
        worst = float(np.max(np.linalg.eigvals(A22).real))
        if worst >= 0:
            raise ReductionError(
                f"{block} has an eigenvalue with real part {worst:.3g} >= 0: those states "
                f"are not a stable fast subsystem, so x2' = 0 is not where they settle; "
                f"keep them (or pass check_fast=False to get the DC-matching model anyway)")
    X = _solve_checked(A22, np.column_stack([A21, B[fast]]), block,
                       "dx2/dt = 0 does not determine the fast states (they include "
                       "an integrator or a pole at 0); keep them", max_cond)
    XA, XB = X[:, :len(kept)], X[:, len(kept):]
    return StateSpace(
        A=A11 - A12 @ XA, B=B[kept] - A12 @ XB,
        C=C[:, kept] - C[:, fast] @ XA, D=sys.D - C[:, fast] @ XB,
        state_names=[names[k] for k in kept], input_names=sys.input_names,
        output_names=sys.output_names)


# ---------------------------------------------------------------------------
# linearization
# ---------------------------------------------------------------------------

def _jacobian(g: Callable[[np.ndarray], np.ndarray], z0: np.ndarray, rows: int,
              eps: float, what: str) -> np.ndarray:
    """Central-difference Jacobian ``dg/dz`` at z0: ``(g(z + h e_j) - g(z - h e_j)) / 2h``.

    Step ``h_j = eps * max(1, |z_j|)``, rounded so that ``z_j + h_j`` is exactly
    representable: then the divisor is the step actually taken.
    """
    J = np.empty((rows, z0.size))
    for j in range(z0.size):
        h = eps * max(1.0, abs(z0[j]))
        h = (z0[j] + h) - z0[j]
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        J[:, j] = (_call(g, zp, rows, what) - _call(g, zm, rows, what)) / (2.0 * h)
    return J


def _call(g: Callable[[np.ndarray], np.ndarray], z: np.ndarray, rows: int,
          what: str) -> np.ndarray:
    out = np.asarray(g(z), dtype=float).reshape(-1)
    if out.shape != (rows,):
        raise ReductionError(f"{what} returned {out.shape[0]} values, expected {rows}")
    if not np.all(np.isfinite(out)):
        raise ReductionError(f"{what} returned NaN or inf near the operating point")
    return out


def linearize(f: Callable, x0, u0, *, h: Callable | None = None, eps: float | None = None,
              state_names: Sequence[str] = (), input_names: Sequence[str] = (),
              output_names: Sequence[str] = (),
              equilibrium_tol: float | None = None) -> StateSpace:
    """Linear model of ``x' = f(x, u)`` (and ``y = h(x, u)``) at ``(x0, u0)``.

    ``A = df/dx``, ``B = df/du``, ``C = dh/dx``, ``D = dh/du`` by central
    differences (truncation error O(eps^2), rounding O(machine eps / eps); the
    default relative step eps = machine_eps^(1/3) ~ 6e-6 balances the two, for
    about 10 correct digits on smooth functions). Without ``h`` the outputs are
    the states (C = I, D = 0).

    The model is in deviations: x - x0, u - u0, y - h(x0, u0). It describes
    motion near the point only if the point is an equilibrium, f(x0, u0) = 0;
    with ``equilibrium_tol`` set, ``||f(x0, u0)||_inf`` above it is a
    :class:`ReductionError` rather than a model that silently drops the drift.
    """
    x0 = np.atleast_1d(np.asarray(x0, dtype=float)).reshape(-1)
    u0 = np.atleast_1d(np.asarray(u0, dtype=float)).reshape(-1)
    if eps is None:
        eps = float(np.finfo(float).eps) ** (1.0 / 3.0)
    if not (eps > 0 and math.isfinite(eps)):
        raise ReductionError(f"eps must be a positive relative step, got {eps!r}")
    n, m = x0.size, u0.size
    state_names = _names(state_names, n, "x", "state")
    f0 = _call(lambda x: f(x, u0), x0, n, "f(x, u)")
    if equilibrium_tol is not None and np.max(np.abs(f0), initial=0.0) > equilibrium_tol:
        raise ReductionError(
            f"(x0, u0) is not an equilibrium: f(x0, u0) = {f0.tolist()} "
            f"(tolerance {equilibrium_tol:g}); the linear model would miss that drift")
    A = _jacobian(lambda x: f(x, u0), x0, n, eps, "f(x, u)")
    B = _jacobian(lambda u: f(x0, u), u0, n, eps, "f(x, u)")
    if h is None:
        C, D = np.eye(n), np.zeros((n, m))
        output_names = output_names or state_names  # y = x: outputs are the states
    else:
        p = np.asarray(h(x0, u0), dtype=float).reshape(-1).size
        C = _jacobian(lambda x: h(x, u0), x0, p, eps, "h(x, u)")
        D = _jacobian(lambda u: h(x0, u), u0, p, eps, "h(x, u)")
    return StateSpace(A, B, C, D, state_names=state_names, input_names=input_names,
                      output_names=output_names)


# ---------------------------------------------------------------------------
# fidelity of a candidate trace against a reference trace
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SignalFidelity:
    """How far one signal of a candidate trace is from the reference.

    Errors are candidate - reference over the first ``samples`` samples (the
    common prefix); ``time_of_max`` is ``index * period`` of the largest error.
    """

    name: str
    max_abs_error: float
    time_of_max: float
    rms_error: float
    reference_min: float
    reference_max: float
    samples: int
    reference_samples: int
    candidate_samples: int

    @property
    def reference_range(self) -> float:
        return self.reference_max - self.reference_min

    @property
    def relative_error(self) -> float:
        """``max_abs_error / reference_range``: comparable across units.

        A constant reference has no range: 0 if matched exactly, else inf.
        """
        if self.reference_range > 0:
            return self.max_abs_error / self.reference_range
        return 0.0 if self.max_abs_error == 0 else math.inf

    @property
    def truncated(self) -> bool:
        return self.samples < max(self.reference_samples, self.candidate_samples)


@dataclass(frozen=True)
class FidelityReport:
    """Per-signal fidelity of a candidate against a reference, in the order asked."""

    signals: tuple[SignalFidelity, ...]
    period: float
    notes: tuple[str, ...] = field(default=())

    def __getitem__(self, name: str) -> SignalFidelity:
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(name)

    def __iter__(self):
        return iter(self.signals)

    def __len__(self) -> int:
        return len(self.signals)

    @property
    def truncated(self) -> tuple[str, ...]:
        """Names of signals compared on a common prefix shorter than a trace."""
        return tuple(s.name for s in self.signals if s.truncated)

    def worst(self) -> SignalFidelity:
        """The signal with the largest error relative to its reference range.

        Relative, because signals come in different units: 0.1 m of altitude
        and 0.1 rad of pitch are not the same miss.
        """
        return max(self.signals, key=lambda s: s.relative_error)

    def __str__(self) -> str:
        head = ("signal", "max |err|", "at t [s]", "rms err", "ref range", "max/range")
        rows = [(s.name, f"{s.max_abs_error:.4g}", f"{s.time_of_max:.4g}",
                 f"{s.rms_error:.4g}", f"{s.reference_range:.4g}",
                 _percent(s.relative_error)) for s in self.signals]
        widths = [max(len(r[c]) for r in [head, *rows]) for c in range(len(head))]
        lines = ["  ".join(v.ljust(w) if c == 0 else v.rjust(w)
                           for c, (v, w) in enumerate(zip(r, widths, strict=True)))
                 for r in [head, *rows]]
        lines.insert(1, "  ".join("-" * w for w in widths))
        lines.append(f"worst: {self.worst().name}")
        lines.extend(self.notes)
        return "\n".join(lines)


def _percent(x: float) -> str:
    return "inf" if math.isinf(x) else f"{100 * x:.3g}%"


def _signal(trace: Mapping[str, object], name: str, side: str) -> np.ndarray:
    if name not in trace:
        have = ", ".join(sorted(trace)) or "none"
        raise ReductionError(f"signal {name!r} is missing from the {side} trace "
                             f"(it has: {have})")
    a = np.asarray(trace[name], dtype=float)
    if a.ndim != 1:
        raise ReductionError(f"signal {name!r} of the {side} trace must be one-dimensional, "
                             f"got shape {a.shape}")
    return a


def compare_traces(reference: Mapping[str, object], candidate: Mapping[str, object],
                   signals: Sequence[str], period: float) -> FidelityReport:
    """Compare ``candidate`` with ``reference`` on ``signals`` sampled every ``period`` s.

    For each signal, over the common prefix of the two arrays (length
    ``N = min(len(ref), len(cand))``; the report notes any truncation)::

        e_k = cand_k - ref_k
        max_abs_error = max_k |e_k|,   time_of_max = argmax_k |e_k| * period,
        rms_error = sqrt(mean_k e_k^2),  reference range = max - min of ref[:N].

    A missing signal, an empty prefix or a NaN/inf sample is a
    :class:`ReductionError` naming the signal: such a comparison says nothing.
    """
    if isinstance(signals, str):
        signals = [signals]
    if not signals:
        raise ReductionError("compare_traces needs at least one signal name")
    if not (isinstance(period, (int, float)) and period > 0 and math.isfinite(period)):
        raise ReductionError(f"period must be a positive number of seconds, got {period!r}")
    results, notes = [], []
    for name in signals:
        ref = _signal(reference, name, "reference")
        cand = _signal(candidate, name, "candidate")
        n = min(ref.size, cand.size)
        if n == 0:
            raise ReductionError(f"signal {name!r} has no sample in "
                                 f"{'the reference' if ref.size == 0 else 'the candidate'}")
        r, c = ref[:n], cand[:n]
        for arr, side in ((r, "reference"), (c, "candidate")):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ReductionError(f"signal {name!r} of the {side} trace is NaN or inf "
                                     f"at t={bad[0] * period:g} s")
        err = c - r
        k = int(np.argmax(np.abs(err)))
        results.append(SignalFidelity(
            name=name, max_abs_error=float(abs(err[k])), time_of_max=k * float(period),
            rms_error=float(np.sqrt(np.mean(err ** 2))),
            reference_min=float(r.min()), reference_max=float(r.max()),
            samples=n, reference_samples=ref.size, candidate_samples=cand.size))
        if ref.size != cand.size:
            notes.append(f"{name!r}: compared on the common prefix of {n} samples "
                         f"(reference has {ref.size}, candidate {cand.size})")
    return FidelityReport(tuple(results), float(period), tuple(notes))
