"""Tests of pytest_cpsprop.reduction: each reduction against the full model."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pytest_cpsprop import reduction
from pytest_cpsprop.errors import CpsError, ReductionError
from pytest_cpsprop.reduction import (
    AffineCondensation,
    StateSpace,
    SymmetricPencil,
    compare_traces,
    condense,
    expm,
    linearize,
    residualize,
)


def random_spd(rng: np.random.Generator, n: int) -> np.ndarray:
    M = rng.standard_normal((n, n))
    return M @ M.T + n * np.eye(n)


def relative(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# ---------------------------------------------------------------------------
# static condensation
# ---------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 30), seed=st.integers(0, 2**32 - 1),
       loads=st.sampled_from([None, 1, 3]), data=st.data())
def test_condensation_matches_full_solve(n, seed, loads, data):
    rng = np.random.default_rng(seed)
    K = random_spd(rng, n)
    F = rng.standard_normal(n) if loads is None else rng.standard_normal((n, loads))
    p = data.draw(st.integers(1, n))
    keep = list(rng.permutation(n)[:p])  # any order, not sorted
    full = np.linalg.solve(K, F)

    c = condense(K, F, keep)

    u_p = np.linalg.solve(c.K, c.F)
    assert np.allclose(u_p, full[keep], rtol=1e-10, atol=1e-12)
    assert np.allclose(c.recover(u_p), full[c.internal], rtol=1e-10, atol=1e-12)
    assert np.allclose(c.expand(u_p), full, rtol=1e-10, atol=1e-12)
    assert np.allclose(c.solve(), full, rtol=1e-10, atol=1e-12)
    assert c.solve().shape == F.shape


def test_condensed_operator_is_the_schur_complement_and_symmetric():
    rng = np.random.default_rng(3)
    K = random_spd(rng, 8)
    keep, internal = [6, 1, 3], [0, 2, 4, 5, 7]
    c = condense(K, None, keep)
    Kpp, Kpi = K[np.ix_(keep, keep)], K[np.ix_(keep, internal)]
    Kii, Kip = K[np.ix_(internal, internal)], K[np.ix_(internal, keep)]
    schur = Kpp - Kpi @ np.linalg.solve(Kii, Kip)
    assert np.allclose(c.K, schur, rtol=1e-12)
    assert np.array_equal(c.K, c.K.T)  # exactly, so a Cholesky downstream works
    assert list(c.keep) == keep and list(c.internal) == internal
    assert c.F is None
    # without a load the internal unknowns follow the kept ones homogeneously
    u = rng.standard_normal(3)
    assert np.allclose(c.recover(u), -np.linalg.solve(Kii, Kip @ u))
    with pytest.raises(ReductionError, match="without a load"):
        c.solve()


def test_keep_as_mask_equals_keep_as_indices():
    rng = np.random.default_rng(4)
    K, F = random_spd(rng, 6), rng.standard_normal(6)
    mask = np.array([True, False, False, True, False, True])
    a, b = condense(K, F, mask), condense(K, F, [0, 3, 5])
    assert np.array_equal(a.K, b.K) and np.array_equal(a.F, b.F)


@pytest.mark.parametrize("keep, message", [
    ([], "keep at least one"),
    ([0, 0], "listed twice"),
    ([7], "indices 0 to 5"),
    (["a"], "no unknown has that name"),
])
def test_bad_keep_is_refused(keep, message):
    with pytest.raises(ReductionError, match=message):
        condense(np.eye(6), None, keep)


def test_mismatched_load_is_refused():
    with pytest.raises(ReductionError, match=r"shape \(4,\) or \(4, m\)"):
        condense(np.eye(4), np.ones(3), [0])


def test_keeping_everything_is_the_identity_reduction():
    rng = np.random.default_rng(5)
    K, F = random_spd(rng, 4), rng.standard_normal(4)
    c = condense(K, F, [3, 2, 1, 0])
    assert np.array_equal(c.K, K[::-1, ::-1]) and np.allclose(c.solve(), np.linalg.solve(K, F))


# -- a 1-D finite-element bar with closed forms ------------------------------

def bar(n_el: int, L: float, EA) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness of a bar of linear elements fixed at x=0; unknowns are nodes 1..n_el.

    ``EA`` is a constant or a function of the element's midpoint.
    """
    h = L / n_el
    x = np.linspace(0.0, L, n_el + 1)
    K = np.zeros((n_el + 1, n_el + 1))
    for e in range(n_el):
        ea = EA((x[e] + x[e + 1]) / 2) if callable(EA) else EA
        K[e:e + 2, e:e + 2] += ea / h * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return K[1:, 1:], x[1:]  # drop the fixed node


def uniform_load(n_el: int, L: float, q: float) -> np.ndarray:
    h = L / n_el
    F = np.full(n_el, q * h)  # consistent nodal loads: q h / 2 from each side
    F[-1] = q * h / 2
    return F


L, EA = 2.0, 3.0e5
N_EL = 40


def test_bar_tip_load_condensed_to_the_tip_is_exact():
    K, x = bar(N_EL, L, EA)
    P = 1200.0
    F = np.zeros(N_EL)
    F[-1] = P
    c = condense(K, F, [N_EL - 1])
    assert c.K[0, 0] == pytest.approx(EA / L, rel=1e-12)  # the bar's axial stiffness
    assert c.F[0] == pytest.approx(P, rel=1e-12)
    u = c.solve()
    assert np.allclose(u, P * x / EA, rtol=1e-11)  # linear elements are nodally exact


def test_bar_uniform_load_condensed_to_interface_nodes_is_exact():
    K, x = bar(N_EL, L, EA)
    q = 500.0
    F = uniform_load(N_EL, L, q)
    exact = q * (L * x - x ** 2 / 2) / EA
    interface = [9, 19, 29, N_EL - 1]  # x = L/4, L/2, 3L/4, L
    c = condense(K, F, interface)
    u_p = np.linalg.solve(c.K, c.F)
    assert np.allclose(u_p, exact[interface], rtol=1e-11)
    assert np.allclose(c.recover(u_p), exact[c.internal], rtol=1e-10)
    # condensed onto the tip alone, the equivalent tip load is q L / 2
    tip = condense(K, F, [N_EL - 1])
    assert tip.F[0] == pytest.approx(q * L / 2, rel=1e-12)
    assert tip.solve()[-1] == pytest.approx(q * L ** 2 / (2 * EA), rel=1e-12)


# -- singular internal blocks --------------------------------------------------

def spring_chain(n: int, springs) -> np.ndarray:
    K = np.zeros((n, n))
    for a, b in springs:
        K[np.ix_([a, b], [a, b])] += np.array([[1.0, -1.0], [-1.0, 1.0]])
    return K


def test_floating_internal_part_is_refused_and_named():
    # nodes 4-5 are a spring pair attached to nothing: a rigid-body mode inside Kii
    K = spring_chain(6, [(0, 1), (1, 2), (2, 3), (4, 5)])
    K[0, 0] += 1.0  # ground node 0
    with pytest.raises(ReductionError,
                       match=r"internal block Kii \(indices \[2, 3, 4, 5\]\) is singular"):
        condense(K, np.ones(6), [0, 1])
    # keeping a node of the floating part is the fix the message suggests
    c = condense(K + np.diag([0, 0, 0, 0, 0, 1.0]), np.ones(6), [0, 1])
    assert c.K.shape == (2, 2)


def test_numerically_singular_internal_block_is_refused():
    K = np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0 + 1e-14]])
    with pytest.raises(ReductionError, match=r"Kii \(indices \[1, 2\]\) is singular to "
                                             r"working precision.*condition number"):
        condense(K, None, [0])
    assert issubclass(ReductionError, CpsError)


def test_long_index_lists_are_abbreviated():
    K = np.zeros((40, 40))
    K[0, 0] = 1.0
    with pytest.raises(ReductionError) as info:
        condense(K, None, [0])
    assert "(39 in all)" in str(info.value) and len(str(info.value)) < 400


def test_no_explicit_inverse_anywhere():
    assert "linalg.inv" not in inspect.getsource(reduction)


# ---------------------------------------------------------------------------
# affine parametric condensation
# ---------------------------------------------------------------------------

def port_problem(rng: np.random.Generator, n: int, keep: list[int]):
    """SCRBE-like terms: a fixed stiffness plus parametric port and coupling terms.

    Term 0 is the only one with an internal block. Terms 1-2 live on the kept
    unknowns (port springs), term 3 on the kept-internal coupling.
    """
    internal = [k for k in range(n) if k not in keep]
    K0 = random_spd(rng, n) * 4
    terms = [K0]
    for _ in range(2):
        R = rng.standard_normal((len(keep), len(keep)))
        Kq = np.zeros((n, n))
        Kq[np.ix_(keep, keep)] = R @ R.T
        terms.append(Kq)
    Kc = np.zeros((n, n))
    Cp = 0.3 * rng.standard_normal((len(keep), len(internal)))
    Kc[np.ix_(keep, internal)] = Cp
    Kc[np.ix_(internal, keep)] = Cp.T
    terms.append(Kc)
    loads = [rng.standard_normal(n) for _ in range(3)]
    return terms, loads


def thetas(mu: np.ndarray) -> np.ndarray:
    return np.array([1.0, mu[0], mu[1] ** 2, math.sin(mu[2])])


def full_solve(terms, loads, theta, phi):
    K = sum(t * Kq for t, Kq in zip(theta, terms, strict=True))
    F = sum(f * Ff for f, Ff in zip(phi, loads, strict=True))
    return K, F, np.linalg.solve(K, F)


def test_affine_exact_path_matches_full_solve_for_random_mu():
    rng = np.random.default_rng(11)
    n, keep = 25, [3, 10, 17, 24]
    terms, loads = port_problem(rng, n, keep)
    affine = AffineCondensation(terms, keep, loads)
    assert affine.path == "exact" and affine.internal_terms == (0,)
    for _ in range(20):
        mu = rng.uniform(0.1, 2.0, size=3)
        phi = rng.standard_normal(3)
        K, F, u = full_solve(terms, loads, thetas(mu), phi)
        c = affine.evaluate(thetas(mu), phi)
        assert relative(c.solve(), u) < 1e-10
        direct = condense(K, F, keep)
        assert relative(c.K, direct.K) < 1e-10 and relative(c.F, direct.F) < 1e-10


def test_affine_exact_path_with_a_varying_internal_coefficient():
    # Kii(mu) = theta_0(mu) Kii_0: still exact, the Schur term scales by 1/theta_0
    rng = np.random.default_rng(12)
    n, keep = 15, [0, 7, 14]
    terms, loads = port_problem(rng, n, keep)
    affine = AffineCondensation(terms, keep, loads)
    for _ in range(10):
        theta = np.concatenate([[rng.uniform(0.2, 5.0)], rng.uniform(-1, 2, size=3)])
        phi = rng.standard_normal(3)
        _, _, u = full_solve(terms, loads, theta, phi)
        assert relative(affine.evaluate(theta, phi).solve(), u) < 1e-10
    theta[0] = 0.0
    with pytest.raises(ReductionError, match=r"internal block Kii .* singular at this "
                                             r"parameter.*theta\[0\] = 0"):
        affine.evaluate(theta, phi)


def test_affine_general_path_matches_full_solve_for_random_mu():
    # A bar in three segments whose stiffnesses are the parameters: every
    # segment's own nodes are internal, so several terms touch Kii.
    n_el, segments = 30, 3
    x_nodes = np.linspace(0, L, n_el + 1)[1:]
    terms = []
    for s in range(segments):
        K, _ = bar(n_el, L, lambda xm, s=s: 1.0 if s * L / 3 <= xm < (s + 1) * L / 3 else 0.0)
        terms.append(K)
    tip = np.zeros(n_el)
    tip[-1] = 1.0
    q_load = uniform_load(n_el, L, 1.0)
    keep = [9, 19, 29]  # segment interfaces and the tip
    affine = AffineCondensation(terms, keep, [tip, q_load])
    assert affine.path == "general" and affine.internal_terms == (0, 1, 2)
    rng = np.random.default_rng(13)
    for _ in range(20):
        ea = rng.uniform(1e4, 1e6, size=3)
        phi = rng.uniform(-2e3, 2e3, size=2)
        _, _, u = full_solve(terms, [tip, q_load], ea, phi)
        c = affine.evaluate(ea, phi)
        assert relative(c.solve(), u) < 1e-10
    # and the closed form for a pure tip load: u(x) = P * integral_0^x ds / EA(s)
    P = 1000.0
    u = affine.evaluate(ea, [P, 0.0]).solve()
    compliance = np.array([sum(min(max(xk - s * L / 3, 0), L / 3) / ea[s]
                               for s in range(3)) for xk in x_nodes])
    assert np.allclose(u, P * compliance, rtol=1e-10)


def test_affine_general_and_exact_paths_agree():
    rng = np.random.default_rng(14)
    terms, loads = port_problem(rng, 12, [2, 5])
    exact = AffineCondensation(terms, [2, 5], loads)
    general = AffineCondensation(terms, [2, 5], loads, method="general")
    theta, phi = [1.3, 0.4, 0.8, -0.5], [1.0, 2.0, -1.0]
    a, b = exact.evaluate(theta, phi), general.evaluate(theta, phi)
    assert relative(a.K, b.K) < 1e-12 and relative(a.F, b.F) < 1e-12
    u = rng.standard_normal(2)
    assert relative(a.expand(u), b.expand(u)) < 1e-12


@pytest.mark.parametrize("method", ["auto", "general"])
def test_affine_with_several_load_cases_and_without_loads(method):
    rng = np.random.default_rng(19)
    n, keep = 14, [1, 6, 13]
    terms, _ = port_problem(rng, n, keep)
    loads = [rng.standard_normal((n, 2)) for _ in range(2)]  # two load cases per term
    theta, phi = [0.9, 1.2, 0.1, 0.7], [0.5, -1.5]
    K, _, u = full_solve(terms, loads, theta, phi)
    c = AffineCondensation(terms, keep, loads, method=method).evaluate(theta, phi)
    assert c.F.shape == (3, 2) and relative(c.solve(), u) < 1e-10
    with pytest.raises(ReductionError, match="one column per load case"):
        c.recover(np.ones(3))
    bare = AffineCondensation(terms, keep, method=method).evaluate(theta)
    assert bare.F is None and relative(bare.K, condense(K, None, keep).K) < 1e-12
    u_p = rng.standard_normal(3)
    assert relative(bare.expand(u_p), condense(K, None, keep).expand(u_p)) < 1e-12


class SolveRecorder:
    """Wraps numpy.linalg.solve and records the size of every system solved."""

    def __init__(self, monkeypatch):
        self.sizes: list[int] = []
        real = np.linalg.solve

        def solve(a, b):
            self.sizes.append(np.shape(a)[0])
            return real(a, b)

        monkeypatch.setattr(np.linalg, "solve", solve)


def test_exact_path_does_no_solve_of_internal_size_online(monkeypatch):
    rng = np.random.default_rng(15)
    n, keep = 30, [4, 12, 20]
    n_internal = n - len(keep)
    terms, loads = port_problem(rng, n, keep)
    exact = AffineCondensation(terms, keep, loads)
    general = AffineCondensation(terms, keep, loads, method="general")
    recorder = SolveRecorder(monkeypatch)

    c = exact.evaluate(thetas(np.array([0.5, 1.5, 0.3])), [1.0, 0.0, 2.0])
    c.solve()  # the |p| x |p| solve and the recovery of the internal unknowns
    assert n_internal not in recorder.sizes
    assert recorder.sizes == [len(keep)]

    recorder.sizes.clear()  # the counter does see the general path's solve
    general.evaluate(thetas(np.array([0.5, 1.5, 0.3])), [1.0, 0.0, 2.0])
    assert recorder.sizes == [n_internal]


def test_forcing_the_exact_path_when_impossible_is_refused():
    rng = np.random.default_rng(16)
    A, B = random_spd(rng, 6), random_spd(rng, 6)
    with pytest.raises(ReductionError, match=r"terms \[0, 1\] all touch internal block Kii"):
        AffineCondensation([A, B], [0, 1], method="exact")


def test_declared_internal_terms_are_checked_and_tiny_blocks_dropped():
    rng = np.random.default_rng(17)
    terms, loads = port_problem(rng, 10, [0, 9])
    noisy = terms[1].copy()
    noisy[4, 4] = 1e-15 * np.abs(terms[0]).max()  # assembly round-off in Kii
    terms = [terms[0], noisy, terms[2], terms[3]]
    assert AffineCondensation(terms, [0, 9], loads).path == "general"
    declared = AffineCondensation(terms, [0, 9], loads, internal_terms=[0])
    assert declared.path == "exact"
    theta, phi = [1.0, 0.7, 0.2, 0.4], [1.0, 1.0, 1.0]
    _, _, u = full_solve(terms, loads, theta, phi)
    assert relative(declared.evaluate(theta, phi).solve(), u) < 1e-10
    with pytest.raises(ReductionError, match="term 3 is not in internal_terms"):
        bad = [t.copy() for t in terms]
        bad[3][5, 5] = 1.0
        AffineCondensation(bad, [0, 9], loads, internal_terms=[0])


def test_affine_coefficient_counts_are_checked():
    rng = np.random.default_rng(18)
    terms, loads = port_problem(rng, 8, [0])
    affine = AffineCondensation(terms, [0], loads)
    with pytest.raises(ReductionError, match="theta must have 4"):
        affine.evaluate([1.0, 2.0], [1.0, 1.0, 1.0])
    with pytest.raises(ReductionError, match="phi must have 3"):
        affine.evaluate([1.0] * 4)


def test_affine_singular_fixed_internal_block_is_refused_offline():
    K = spring_chain(5, [(0, 1), (3, 4)])  # nodes 2 isolated, 3-4 floating
    K[0, 0] += 1
    port = np.zeros((5, 5))
    port[0, 0] = 1.0
    with pytest.raises(ReductionError, match=r"internal block Kii \(indices \[1, 2, 3, 4\]\)"):
        AffineCondensation([K, port], [0])


# ---------------------------------------------------------------------------
# one-parameter symmetric operators
# ---------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 24), rank=st.integers(0, 24), seed=st.integers(0, 2**32 - 1),
       s=st.floats(0.0, 1e3))
def test_pencil_solves_as_a_direct_solve_does(n, rank, seed, s):
    """(A + s E)^-1 b from the pencil is the LU solve's, to rounding, for E
    of any rank, positive semidefinite or indefinite (then inside its range)."""
    rng = np.random.default_rng(seed)
    A = random_spd(rng, n)
    U = rng.standard_normal((n, min(rank, n)))
    E = U @ np.diag(rng.uniform(-1.0, 1.0, U.shape[1])) @ U.T
    pencil = SymmetricPencil(A, E)
    s = min(s, 0.5 * pencil.high)
    b = rng.standard_normal(n)
    direct = np.linalg.solve(A + s * E, b)
    assert relative(pencil.solve(s, b), direct) < 1e-9


def test_pencil_of_a_positive_semidefinite_term_holds_for_every_positive_s():
    rng = np.random.default_rng(5)
    A, U = random_spd(rng, 6), rng.standard_normal((6, 2))
    pencil = SymmetricPencil(A, U @ U.T)
    assert pencil.high == math.inf and pencil.low < 0
    b = rng.standard_normal(6)
    for s in (0.0, 1e-3, 7.0, 1e6):
        assert relative(pencil.solve(s, b), np.linalg.solve(A + s * U @ U.T, b)) < 1e-9
    y = pencil.project(b)
    assert np.array_equal(pencil.solve_projected(7.0, y), pencil.solve(7.0, b))


def test_pencil_refuses_what_it_cannot_solve():
    A = np.diag([2.0, 1.0])
    with pytest.raises(ReductionError, match="not positive definite"):
        SymmetricPencil(-A, A)
    with pytest.raises(ReductionError, match="not symmetric"):
        SymmetricPencil(A, np.array([[0.0, 1.0], [0.0, 0.0]]))
    with pytest.raises(ReductionError, match="ill-conditioned"):
        SymmetricPencil(np.diag([1.0, 1e-14]), A)
    pencil = SymmetricPencil(A, -np.eye(2))    # A - s I: singular at s = 1
    assert pencil.high == pytest.approx(1.0)
    with pytest.raises(ReductionError, match=r"not positive definite at s = 1\.5"):
        pencil.solve(1.5, np.ones(2))


# ---------------------------------------------------------------------------
# matrix exponential and simulation
# ---------------------------------------------------------------------------

def test_expm_against_closed_forms():
    rng = np.random.default_rng(21)
    S = rng.standard_normal((6, 6))
    S = 4 * (S + S.T)  # symmetric, norm well above 1/2: exercises the squaring
    w, V = np.linalg.eigh(S)
    ref = V @ np.diag(np.exp(w)) @ V.T
    assert relative(expm(S), ref) < 1e-12
    t = 2.5  # a rotation generator
    R = expm(np.array([[0.0, -t], [t, 0.0]]))
    assert np.allclose(R, [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]],
                       atol=1e-14)
    N = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])  # nilpotent
    assert np.allclose(expm(3 * N), np.eye(3) + 3 * N + 4.5 * N @ N, atol=1e-13)
    assert np.array_equal(expm(np.zeros((3, 3))), np.eye(3))


def test_zero_order_hold_simulation_is_exact_for_a_step():
    a, b = 40.0, 3.0  # a stiff pole, sampled coarsely on purpose
    sys = StateSpace([[-a]], [[b]], [[1.0]])
    r = sys.simulate(np.ones(101), dt=0.05)
    assert np.allclose(r.y[:, 0], b / a * (1 - np.exp(-a * r.t)), rtol=1e-12, atol=1e-15)
    # an integrator (singular A) discretizes fine too
    integ = StateSpace([[0.0]], [[2.0]], [[1.0]]).simulate(np.ones(11), dt=0.1)
    assert np.allclose(integ.y[:, 0], 2.0 * integ.t)


def test_response_signals_by_name():
    sys = StateSpace(-np.eye(2), [[1.0], [0.0]], [[1.0, 0.0]], state_names=["a", "y"],
                     output_names=["y"])
    r = sys.simulate(np.ones(4), 0.1, x0=[0.0, 5.0])
    sig = r.signals()
    assert set(sig) == {"a", "y"} and np.array_equal(sig["y"], r.y[:, 0])  # output wins
    assert set(r.signals(states=False)) == {"y"}
    with pytest.raises(ReductionError, match=r"u must have shape \(N, 1\)"):
        sys.simulate(np.ones((4, 2)), 0.1)


def test_state_space_shapes_are_checked():
    with pytest.raises(ReductionError, match=r"B must have shape \(2, \*\)"):
        StateSpace(np.eye(2), np.ones((3, 1)), np.ones((1, 2)))
    with pytest.raises(ReductionError, match="2 state names given for 3"):
        StateSpace(np.eye(3), np.ones((3, 1)), np.ones((1, 3)), state_names=["a", "b"])
    sys = StateSpace(-np.eye(2), np.ones((2, 1)), np.ones((1, 2)))
    assert sys.state_names == ("x0", "x1") and sys.D.shape == (1, 1)
    with pytest.raises(ReductionError, match="DC gain is infinite"):
        StateSpace(np.zeros((1, 1)), [[1.0]], [[1.0]]).dc_gain()


# ---------------------------------------------------------------------------
# residualization
# ---------------------------------------------------------------------------

def random_stable(rng: np.random.Generator, n: int, m: int, p: int) -> StateSpace:
    """A + A^T negative definite, so A and every principal block of it are stable."""
    M, W = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    A = -(M @ M.T / n + 0.2 * np.eye(n)) + (W - W.T)
    return StateSpace(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                      rng.standard_normal((p, m)))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 12), m=st.integers(1, 3), p=st.integers(1, 3),
       seed=st.integers(0, 2**32 - 1), data=st.data())
def test_residualization_preserves_the_dc_gain(n, m, p, seed, data):
    rng = np.random.default_rng(seed)
    sys = random_stable(rng, n, m, p)
    k = data.draw(st.integers(1, n))
    keep = sorted(rng.permutation(n)[:k].tolist())
    red = residualize(sys, keep)
    assert red.n_states == k and red.state_names == tuple(f"x{i}" for i in keep)
    assert relative(red.dc_gain(), sys.dc_gain()) < 1e-12


def closed_loop_altitude(tau: float) -> StateSpace:
    """Vertical axis of a 1.5 kg vehicle under an altitude PID, with a motor lag.

    States: altitude z, climb rate vz, thrust T (deviation from hover thrust),
    integral of altitude error iz. Input: altitude reference r.
        z' = vz,  m vz' = T - c vz,  tau T' = T_cmd - T,  iz' = r - z,
        T_cmd = kp (r - z) - kd vz + ki iz
    """
    m, c = 1.5, 0.3             # kg, N s/m linear drag
    kp, kd, ki = 6.0, 4.5, 1.5  # closed-loop poles near -0.33 and -1.5 +- 1j rad/s
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, -c / m, 1 / m, 0.0],
                  [-kp / tau, -kd / tau, -1 / tau, ki / tau],
                  [-1.0, 0.0, 0.0, 0.0]])
    B = np.array([[0.0], [0.0], [kp / tau], [1.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return StateSpace(A, B, C, state_names=["z", "vz", "T", "iz"], input_names=["r"],
                      output_names=["z_out", "vz_out"])


def step_error(tau: float, step: float = 1.0):
    full = closed_loop_altitude(tau)
    red = residualize(full, ["z", "vz", "iz"])  # the motor lag is the fast state
    dt, n = 0.005, 2001                        # 10 s
    u = np.full(n, step)
    report = compare_traces(full.simulate(u, dt).signals(), red.simulate(u, dt).signals(),
                            ["z_out", "vz_out"], dt)
    return full, red, report


def test_residualized_motor_lag_matches_the_slow_altitude_response():
    tau = 0.03
    full, red, report = step_error(tau)
    assert max(full.poles().real) < 0 and min(full.poles().real) < -25  # two time scales
    assert red.state_names == ("z", "vz", "iz") and red.output_names == full.output_names
    assert np.allclose(red.dc_gain(), full.dc_gain(), rtol=1e-12)
    # Stated tolerance: altitude within 2% of the 1 m step over the whole 10 s
    # (measured: about 1.2%, largest during the first rise, at t ~ 0.3 s).
    assert report["z_out"].max_abs_error < 0.02
    assert report["z_out"].rms_error < 0.005
    # The error is the dropped time scale: it shrinks with the motor time constant.
    errors = [step_error(t)[2]["z_out"].max_abs_error for t in (0.05, 0.03, 0.02)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] / errors[0] < 0.5


def test_singular_fast_block_is_refused_and_named():
    # x1 is an integrator of x0: freezing it (x1' = 0) does not determine it
    sys = StateSpace([[-1.0, 0.0], [1.0, 0.0]], [[1.0], [0.0]], [[1.0, 1.0]],
                     state_names=["v", "pos"])
    with pytest.raises(ReductionError,
                       match=r"fast block A22 \(states \['pos'\]\) is singular"):
        residualize(sys, ["v"], check_fast=False)
    with pytest.raises(ReductionError, match=r"fast block A22 \(states \['pos'\]\) has an "
                                             r"eigenvalue with real part 0"):
        residualize(sys, ["v"])


def test_unknown_state_name_is_refused():
    sys = closed_loop_altitude(0.03)
    with pytest.raises(ReductionError, match="no state has that name"):
        residualize(sys, ["altitude"])


# ---------------------------------------------------------------------------
# linearization
# ---------------------------------------------------------------------------

def test_linearize_recovers_known_jacobians():
    def f(x, u):
        return np.array([x[0] * x[1] + math.sin(u[0]),
                         x[0] ** 2 - u[1] * x[1],
                         math.exp(x[2]) * u[0]])

    def h(x, u):
        return np.array([x[0] + 2 * x[2] ** 3 + u[1] ** 2])

    x0, u0 = np.array([1.5, -2.0, 0.3]), np.array([0.4, 3.0])
    lin = linearize(f, x0, u0, h=h, state_names=["a", "b", "c"])
    A = [[x0[1], x0[0], 0], [2 * x0[0], -u0[1], 0], [0, 0, math.exp(x0[2]) * u0[0]]]
    B = [[math.cos(u0[0]), 0], [0, -x0[1]], [math.exp(x0[2]), 0]]
    assert np.allclose(lin.A, A, rtol=1e-8, atol=1e-9)
    assert np.allclose(lin.B, B, rtol=1e-8, atol=1e-9)
    assert np.allclose(lin.C, [[1, 0, 6 * x0[2] ** 2]], rtol=1e-8, atol=1e-9)
    assert np.allclose(lin.D, [[0, 2 * u0[1]]], rtol=1e-8, atol=1e-9)
    assert lin.state_names == ("a", "b", "c")
    with pytest.raises(ReductionError, match="not an equilibrium"):
        linearize(f, x0, u0, equilibrium_tol=1e-6)


def test_linearize_without_outputs_names_outputs_after_states():
    lin = linearize(lambda x, u: -x + u[0], [0.0, 0.0], 0.0)
    assert lin.output_names == lin.state_names == ("x0", "x1")
    assert np.array_equal(lin.C, np.eye(2)) and np.allclose(lin.A, -np.eye(2))
    with pytest.raises(ReductionError, match="returned 1 values, expected 2"):
        linearize(lambda x, u: np.array([x[0]]), [0.0, 0.0], 0.0)


def test_linearize_then_residualize_a_nonlinear_vertical_plant():
    m, c, g, tau = 1.5, 0.3, 9.81, 0.03
    kp, kd, ki = 6.0, 4.5, 1.5

    def f(x, u):  # absolute thrust T, hover at T = m g
        z, vz, T, iz = x
        T_cmd = m * g + kp * (u[0] - z) - kd * vz + ki * iz
        return np.array([vz, (T - m * g - c * vz) / m, (T_cmd - T) / tau, u[0] - z])

    lin = linearize(f, [0.0, 0.0, m * g, 0.0], [0.0], equilibrium_tol=1e-9,
                    state_names=["z", "vz", "T", "iz"], input_names=["r"])
    hand = closed_loop_altitude(tau)
    assert np.allclose(lin.A, hand.A, rtol=1e-7, atol=1e-7)
    assert np.allclose(lin.B, hand.B, rtol=1e-7, atol=1e-7)
    assert lin.output_names == lin.state_names
    red = residualize(lin, ["z", "vz", "iz"])
    assert np.allclose(red.dc_gain(), lin.dc_gain(), rtol=1e-10)


# ---------------------------------------------------------------------------
# fidelity report
# ---------------------------------------------------------------------------

def test_compare_traces_values():
    ref = {"z": np.array([0.0, 1.0, 2.0, 3.0, 4.0]), "v": np.array([1.0, 1.0, 1.0, 1.0, 1.0])}
    cand = {"z": np.array([0.0, 1.5, 2.0, 2.0, 4.0]), "v": np.array([1.0, 1.0, 1.0, 1.0, 1.1])}
    report = compare_traces(ref, cand, ["z", "v"], period=0.5)
    z, v = report["z"], report["v"]
    assert z.max_abs_error == 1.0 and z.time_of_max == 1.5
    assert z.rms_error == pytest.approx(math.sqrt((0.25 + 1.0) / 5))
    assert (z.reference_min, z.reference_max, z.reference_range) == (0.0, 4.0, 4.0)
    assert z.relative_error == 0.25
    assert v.max_abs_error == pytest.approx(0.1) and v.time_of_max == 2.0
    assert v.reference_range == 0.0 and v.relative_error == math.inf
    assert report.worst() is v  # any miss on a constant reference is infinitely bad
    assert report.truncated == () and len(report) == 2
    text = str(report)
    assert text.splitlines()[0].split() == ["signal", "max", "|err|", "at", "t", "[s]",
                                            "rms", "err", "ref", "range", "max/range"]
    assert "25%" in text and "worst: v" in text


def test_compare_traces_on_the_common_prefix_says_so():
    ref = {"z": np.arange(10.0)}
    cand = {"z": np.arange(7.0) + 0.1}
    report = compare_traces(ref, cand, ["z"], period=0.1)
    z = report["z"]
    assert z.samples == 7 and z.reference_samples == 10 and z.candidate_samples == 7
    assert z.reference_range == 6.0  # of the compared prefix
    assert z.max_abs_error == pytest.approx(0.1) and z.rms_error == pytest.approx(0.1)
    assert report.truncated == ("z",)
    assert "common prefix of 7 samples (reference has 10, candidate 7)" in str(report)


def test_compare_traces_refuses_what_it_cannot_judge():
    ref = {"z": np.zeros(5)}
    with pytest.raises(ReductionError, match=r"signal 'alt' is missing from the reference"):
        compare_traces(ref, {"alt": np.zeros(5)}, ["alt"], 0.1)
    with pytest.raises(ReductionError, match=r"signal 'z' is missing from the candidate "
                                             r"trace \(it has: none\)"):
        compare_traces(ref, {}, ["z"], 0.1)
    with pytest.raises(ReductionError, match=r"NaN or inf at t=0.2 s"):
        compare_traces(ref, {"z": np.array([0, 0, np.nan, 0, 0])}, ["z"], 0.1)
    with pytest.raises(ReductionError, match="no sample"):
        compare_traces(ref, {"z": np.zeros(0)}, ["z"], 0.1)
    with pytest.raises(ReductionError, match="period"):
        compare_traces(ref, ref, ["z"], 0.0)
