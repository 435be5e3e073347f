r"""The battery pack's thermal network, full and condensed (SCRBE).

Why it is here: a cold pack has a higher internal resistance and less usable
capacity, so it reaches critical battery sooner; the battery monitor
(``battery.py``) takes the pack temperature from this network. It is also
where the paper's physical reduction -- static condensation of a
parametrised field with an offline/online split -- runs inside the example:
the full model solves the whole network, the surrogate a condensed one built
with ``pytest_cpsprop.reduction.AffineCondensation``.

The field
---------
Four pouch cells (4S1P) stacked through their thickness, with acrylic tape
between them, wrapped in PVC heat-shrink, on a foam pad, in an aluminium
tray closed by a lid, inside the body box. The network is the pack's cross
section (z through the stack, y across its width) discretised by finite
volumes over the pack's length (x, along the airflow): ``NY`` columns across,
``NZ`` rows per cell, one row per tape, wrap and air layer, two foam rows;
a column of wrap and of air on each side of the stack; and four tray faces
(lid, two walls, floor), one node each. Conductances are the series
half-cell resistances of neighbouring volumes (the cells' anisotropy: 26.6
W/(m K) in plane, 0.52 through); each tray face loses heat to the air with
``h(u) = H_NATURAL + c sqrt(u)`` over its outer area (laminar flat plate,
``constants.py``), ``u`` the vehicle's airspeed. With ``q`` the pack's I^2 R
heat, spread over the cells by volume, and ``T_a`` the ambient temperature::

    C T' + K(u) T = F(u, q, T_a),
    K(u) = K_cond + h(u) K_conv,   F = q F_gen + h(u) T_a F_conv

an affine decomposition with two terms in K and two in F (theta = (1, h),
phi = (q, h T_a)). The full model steps it by implicit Euler,
``(C/dt + K) T+ = C/dt T + F``: a direct solve of all ``n`` nodes every
``1/THERMAL_RATE`` seconds (K changes with the airspeed), by banded
Cholesky with the tray's faces as the border (``BandedSolver``).

The condensation
----------------
Kept (p): one node per cell row, in the middle column (``NZ`` per cell), and
the four tray faces, where the parameter enters. Eliminated (i): everything
else -- the wrap, tape, foam and air nodes, whose heat capacity is a few
per cent of the pack's, and the other columns of each cell row, which the
cells' in-plane conductivity (fifty times the through-plane one) keeps within
a fraction of a kelvin of the kept column: the heat is made evenly across the
width and little leaves through the edges, so the in-plane profile is shallow
(0.03 K per watt), though it settles slowly (W^2 rho c / (pi^2 k) = 34 s).
Because the parameter touches only kept nodes, the internal block Kii is
the constant K_cond's, so ``AffineCondensation`` takes its exact path:
offline one LU of Kii, online per airspeed a few products of kept-size
arrays and no solve of size |i|::

    K~(u) = Kpp(u) - Kpi Kii^-1 Kip,    F~ = Fp - Kpi Kii^-1 Fi

For the transient the eliminated nodes follow the kept ones quasi-statically
(Guyan): T = G T_p + g with G = [I; -Kii^-1 Kip], so the capacity is
condensed consistently, ``C~ = G^T C G``, once offline (G does not depend on
u). The reduced model steps ``(C~/dt + K~) T_p+ = C~/dt T_p + F~``. It is
exact in steady state (static condensation is) and differs in transients by
what the eliminated nodes' own dynamics would add: ``tests/test_thermal.py``
states and checks the bound, ``benchmarks/run.py --only thermal_condensation``
measures the cost.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pytest_cpsprop.errors import ReductionError
from pytest_cpsprop.reduction import (
    AffineCondensation,
    Condensed,
    SymmetricPencil,
    condense,
)

from . import constants as K

#: columns across the pack's width, rows through each cell
NY = 8
NZ = 3
#: rows of the foam pad
FOAM_ROWS = 2
#: the tray's faces, one node each, in this order after the field's nodes
TRAY_FACES = ("lid", "wall_left", "wall_right", "floor")

ZERO_C = 273.15


def convection_coefficient(airspeed: float) -> float:
    """Outer heat-transfer coefficient h(u) of the tray, W/(m^2 K).

    Natural convection plus the laminar flat-plate average over the body's
    length, ``Nu = 0.664 Re^(1/2) Pr^(1/3)`` (``constants.py`` cites both).
    """
    u = airspeed if airspeed > 0.0 else 0.0
    return K.H_NATURAL + _FORCED * math.sqrt(u)


#: h_forced = _FORCED sqrt(u): 0.664 Pr^(1/3) k / L sqrt(L / nu)
_FORCED = 0.664 * K.AIR_PR ** (1.0 / 3.0) * K.AIR_K / K.FLOW_LENGTH \
    * math.sqrt(K.FLOW_LENGTH / K.AIR_NU)


@dataclass(frozen=True)
class Network:
    """The assembled pack network: capacities, affine terms, and which is what.

    ``capacity[k]`` J/K of node k; ``K_cond``, ``K_conv`` the two operator
    terms (W/K; K_conv per unit h); ``F_gen`` the heat's share per node (sums
    to 1), ``F_conv`` the ambient coupling per unit h T_a (the outer areas);
    ``cell_weight`` the capacity-weighted mean over the cells' nodes (sums
    to 1); ``keep`` the kept nodes of the condensation; ``kinds`` each
    node's material.
    """

    capacity: np.ndarray
    K_cond: np.ndarray
    K_conv: np.ndarray
    F_gen: np.ndarray
    F_conv: np.ndarray
    cell_weight: np.ndarray
    keep: tuple[int, ...]
    kinds: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.capacity)

    def operator(self, h: float) -> np.ndarray:
        return self.K_cond + h * self.K_conv

    def load(self, q: float, h: float, ambient: float) -> np.ndarray:
        return q * self.F_gen + (h * ambient) * self.F_conv


# -- assembly ---------------------------------------------------------------------------
_MATERIALS = {   # k through (z), k across (y), rho c
    "cell": (K.CELL_K_THROUGH, K.CELL_K_IN_PLANE, K.CELL_DENSITY * K.CELL_CP),
    "tape": (K.TAPE_K, K.TAPE_K, K.TAPE_DENSITY * K.TAPE_CP),
    "wrap": (K.WRAP_K, K.WRAP_K, K.WRAP_DENSITY * K.WRAP_CP),
    "foam": (K.FOAM_K, K.FOAM_K, K.FOAM_DENSITY * K.FOAM_CP),
    "air": (K.AIR_K, K.AIR_K, K.AIR_DENSITY * K.AIR_CP),
}


def _rows() -> list[tuple[str, float]]:
    """The field's rows from the floor up: (material, thickness)."""
    rows = [("foam", K.FOAM_THICKNESS / FOAM_ROWS)] * FOAM_ROWS + [("wrap", K.WRAP_THICKNESS)]
    for c in range(K.CELLS):
        if c:
            rows.append(("tape", K.TAPE_THICKNESS))
        rows += [("cell", K.CELL_THICKNESS / NZ)] * NZ
    return [*rows, ("wrap", K.WRAP_THICKNESS), ("air", K.AIR_GAP)]


class _Builder:
    """Nodes and conductances, added one by one (the network is small)."""

    def __init__(self) -> None:
        self.capacity: list[float] = []
        self.kinds: list[str] = []
        self.links: list[tuple[int, int, float]] = []
        self.outer: dict[int, float] = {}     # node -> outer area (m^2)

    def node(self, kind: str, capacity: float) -> int:
        self.capacity.append(capacity)
        self.kinds.append(kind)
        return len(self.capacity) - 1

    def link(self, a: int, b: int, conductance: float) -> None:
        self.links.append((a, b, conductance))


def _series(*resistances: float) -> float:
    return 1.0 / sum(resistances)


def build_network() -> Network:
    """Assemble the full network from ``constants.py`` (see the module docstring)."""
    b = _Builder()
    L, W = K.CELL_LENGTH, K.CELL_WIDTH
    dy = W / NY
    rows = _rows()
    grid: list[list[int]] = []
    for kind, dz in rows:
        rho_c = _MATERIALS[kind][2]
        grid.append([b.node(kind, rho_c * dz * dy * L) for _ in range(NY)])
    faces = {f: b.node("tray", K.TRAY_DENSITY * K.TRAY_CP * K.TRAY_THICKNESS * area)
             for f, area in _tray_areas(rows).items()}
    # inside each row, across y
    for (kind, dz), nodes in zip(rows, grid, strict=True):
        k_y = _MATERIALS[kind][1]
        for a, c in itertools.pairwise(nodes):
            b.link(a, c, k_y * dz * L / dy)
    # between rows, through z: half of each volume in series
    area = dy * L
    for (k1, dz1), (k2, dz2), lower, upper in zip(rows, rows[1:], grid, grid[1:], strict=False):
        g = _series(0.5 * dz1 / (_MATERIALS[k1][0] * area), 0.5 * dz2 / (_MATERIALS[k2][0] * area))
        for a, c in zip(lower, upper, strict=True):
            b.link(a, c, g)
    # the floor under the foam, the lid over the air gap
    foam_k, air_k = _MATERIALS["foam"][0], _MATERIALS["air"][0]
    for a in grid[0]:
        b.link(a, faces["floor"], foam_k * area / (0.5 * rows[0][1]))
    for a in grid[-1]:
        b.link(a, faces["lid"], air_k * area / (0.5 * rows[-1][1]))
    # the sides of the stack (wrap bottom row to wrap top row): wrap, air, wall
    side_rows = range(FOAM_ROWS, len(rows) - 1)
    for side, column in (("wall_left", 0), ("wall_right", NY - 1)):
        for r in side_rows:
            kind, dz = rows[r]
            face = dz * L
            wrap = b.node("wrap", _MATERIALS["wrap"][2] * K.WRAP_THICKNESS * face)
            air = b.node("air", _MATERIALS["air"][2] * K.AIR_GAP * face)
            b.link(grid[r][column], wrap, _series(0.5 * dy / (_MATERIALS[kind][1] * face),
                                                  0.5 * K.WRAP_THICKNESS / (K.WRAP_K * face)))
            b.link(wrap, air, _series(0.5 * K.WRAP_THICKNESS / (K.WRAP_K * face),
                                      0.5 * K.AIR_GAP / (air_k * face)))
            b.link(air, faces[side], air_k * face / (0.5 * K.AIR_GAP))
    # the tray's faces meet at its four long edges: aluminium from the middle
    # of one face to the middle of the next, half a width plus half a height
    edge = K.TRAY_K * K.TRAY_THICKNESS * L / (0.5 * (W + _stack_height(rows)))
    for one, other in (("lid", "wall_left"), ("lid", "wall_right"),
                       ("floor", "wall_left"), ("floor", "wall_right")):
        b.link(faces[one], faces[other], edge)
    for f, area in _tray_areas(rows).items():
        b.outer[faces[f]] = area
    return _assemble(b, grid, rows, faces)


def _stack_height(rows: Sequence[tuple[str, float]]) -> float:
    return sum(dz for _, dz in rows)


def _tray_areas(rows: Sequence[tuple[str, float]]) -> dict[str, float]:
    """Outer area of each tray face (m^2): lid and floor W x L, walls H x L."""
    L, W, H = K.CELL_LENGTH, K.CELL_WIDTH, _stack_height(rows)
    return {"lid": W * L, "wall_left": H * L, "wall_right": H * L, "floor": W * L}


def _assemble(b: _Builder, grid: list[list[int]], rows: Sequence[tuple[str, float]],
              faces: dict[str, int]) -> Network:
    n = len(b.capacity)
    K_cond = np.zeros((n, n))
    for a, c, g in b.links:
        K_cond[a, a] += g
        K_cond[c, c] += g
        K_cond[a, c] -= g
        K_cond[c, a] -= g
    K_conv = np.zeros((n, n))
    F_conv = np.zeros(n)
    for node, area in b.outer.items():
        K_conv[node, node] = area
        F_conv[node] = area
    capacity = np.array(b.capacity)
    cells = [k for r, (kind, _) in enumerate(rows) if kind == "cell" for k in grid[r]]
    F_gen = np.zeros(n)
    F_gen[cells] = 1.0 / len(cells)        # equal volumes: the heat spreads by volume
    weight = np.zeros(n)
    weight[cells] = capacity[cells] / capacity[cells].sum()
    middle = NY // 2
    keep = tuple(grid[r][middle] for r, (kind, _) in enumerate(rows) if kind == "cell") \
        + tuple(faces[f] for f in TRAY_FACES)
    return Network(capacity, K_cond, K_conv, F_gen, F_conv, weight, keep, tuple(b.kinds))


# -- the two models ---------------------------------------------------------------------
class BandedSolver:
    """Direct solves of the network's matrices: banded Cholesky with a border.

    The network is a grid, so ordered by reverse Cuthill-McKee (scipy's
    ``csgraph``) its matrix is banded, except for the four tray faces, which
    touch a whole side each: they are the border, eliminated last.
    ``solve(A, b)`` factors the banded block of A (LAPACK's banded Cholesky,
    ``scipy.linalg.cholesky_banded``), solves it for b and the border's
    columns, then the border's small system: an exact direct solve of all n
    unknowns, which costs O(n w^2) for a band of w instead of a dense LU's
    O(n^3) (the factor of an unchanged banded block is reused).
    """

    def __init__(self, pattern: np.ndarray, border: Sequence[int]) -> None:
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        self.border = np.array(sorted(border), dtype=int)
        inner = np.setdiff1d(np.arange(pattern.shape[0]), self.border)
        graph = csr_matrix(pattern[np.ix_(inner, inner)].astype(np.int8))
        self.order = inner[reverse_cuthill_mckee(graph, symmetric_mode=True)]
        rows, cols = np.nonzero(pattern[np.ix_(self.order, self.order)])
        self.width = int(np.max(np.abs(rows - cols), initial=0))
        #: the last banded block, its factor and its solve for the border's
        #: columns: a step whose block is the same (only the tray's
        #: coefficients changed) reuses them, as any direct solver would
        self._cached: tuple[np.ndarray, ...] | None = None

    def solve(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        from scipy.linalg import cho_solve_banded, cholesky_banded

        p, q = self.order, self.border
        inner = A[np.ix_(p, p)]
        coupling = A[np.ix_(p, q)]
        if self._cached is None or not (np.array_equal(inner, self._cached[0])
                                        and np.array_equal(coupling, self._cached[1])):
            # a new banded block: factor it, and solve it for the border's columns
            factor = cholesky_banded(_lower_band(inner, self.width), lower=True)
            self._cached = (inner, coupling, factor,
                            cho_solve_banded((factor, True), coupling))
        _, _, factor, yc = self._cached
        yb = cho_solve_banded((factor, True), b[p])
        schur = A[np.ix_(q, q)] - coupling.T @ yc
        x = np.empty(len(b))
        x[q] = np.linalg.solve(schur, b[q] - coupling.T @ yb)
        x[p] = yb - yc @ x[q]
        return x


def _lower_band(M: np.ndarray, width: int) -> np.ndarray:
    """The lower band of ``M`` in LAPACK's storage: row i holds diagonal -i."""
    band = np.zeros((width + 1, len(M)))
    for i in range(width + 1):
        band[i, :len(M) - i] = np.diagonal(M, -i)
    return band


class FullPack:
    """The whole network, stepped by implicit Euler: a direct solve of all n
    nodes per step (``BandedSolver``), the matrix assembled anew."""

    name = "full"

    def __init__(self, network: Network | None = None, dt: float = 1.0 / K.THERMAL_RATE) -> None:
        self.network = net = network or build_network()
        self.dt = dt
        self._c_dt = net.capacity / dt
        self.dimension = net.n
        self.solver = BandedSolver((net.K_cond != 0) | (net.K_conv != 0),
                                   np.flatnonzero(net.F_conv).tolist())

    def steady(self, q: float, airspeed: float, ambient: float) -> np.ndarray:
        net, h = self.network, convection_coefficient(airspeed)
        return self.solver.solve(net.operator(h), net.load(q, h, ambient))

    def advance(self, state: np.ndarray, q: float, airspeed: float,
                ambient: float) -> np.ndarray:
        net, h = self.network, convection_coefficient(airspeed)
        A = net.operator(h)
        A[np.diag_indices_from(A)] += self._c_dt
        return self.solver.solve(A, self._c_dt * state + net.load(q, h, ambient))

    def cell_temperature(self, state: np.ndarray, q: float = 0.0, airspeed: float = 0.0,
                         ambient: float = 0.0) -> float:
        """Capacity-weighted mean temperature of the cells (deg C); the load is
        in the state already."""
        return float(self.network.cell_weight @ state)


class CondensedPack:
    """The network condensed onto ``keep`` with ``AffineCondensation`` (exact path).

    Offline: the affine condensation (one LU of the constant internal block)
    and the Guyan capacity ``C~ = G^T C G``. h(u) touches only kept nodes, so
    the condensed operator is affine in h with the kept block of K_conv as its
    slope, ``K~(u) = K~_0 + h(u) K_conv,pp``, and the load is
    ``F~ = q F~_gen + h T_a F_conv,p``: the implicit Euler operator
    ``C~/dt + K~(u)`` and the steady one ``K~(u)`` are each a
    ``SymmetricPencil`` in h, diagonalised once offline. Online, per step:
    two products of the kept size and a scaling, no solve; the same
    temperatures as a solve of ``C~/dt + K~(u)`` to rounding
    (``tests/test_thermal.py``).
    """

    name = "condensed"

    def __init__(self, network: Network | None = None, dt: float = 1.0 / K.THERMAL_RATE,
                 keep: Sequence[int] | None = None) -> None:
        self.network = net = network or build_network()
        self.dt = dt
        self.keep = tuple(net.keep if keep is None else keep)
        self.affine = AffineCondensation([net.K_cond, net.K_conv], self.keep,
                                         [net.F_gen, net.F_conv])
        # G = [I; -Kii^-1 Kip] in the original order: the static shape of the
        # eliminated nodes, recovered from the kept ones with no load (Kii and
        # Kip are K_cond's alone, so G holds for every airspeed)
        G = condense(net.K_cond, None, self.keep).expand(np.eye(len(self.keep)))
        self.capacity = G.T @ (net.capacity[:, None] * G)
        w = net.cell_weight
        self._mean_shape = w @ G
        nothing = np.zeros(len(self.keep))
        self._mean_gen = float(w @ self.affine.evaluate([1.0, 0.0], [1.0, 0.0]).expand(nothing))
        self._mean_conv = float(w @ self.affine.evaluate([1.0, 0.0], [0.0, 1.0]).expand(nothing))
        self._c_dt = self.capacity / dt
        self.dimension = len(self.keep)
        self._pencils(net)

    def _pencils(self, net: Network) -> None:
        """The step and the steady state as pencils in h (see the class docstring)."""
        keep, internal = list(self.keep), self.affine.internal
        if (np.any(net.K_conv[internal]) or np.any(net.K_conv[:, internal])
                or np.any(net.F_conv[internal])):
            raise ReductionError("the convection touches an eliminated node: K~ is not "
                                 "affine in h, keep the tray's faces")
        base = self.affine.evaluate((1.0, 0.0), (1.0, 0.0))     # K~_0 and F~_gen
        assert base.F is not None
        slope = net.K_conv[np.ix_(keep, keep)]
        self._step = SymmetricPencil(self._c_dt + base.K, slope)
        # K~_0 alone is singular (all the heat leaves by convection): the
        # steady pencil starts at the least h, natural convection
        self._still = K.H_NATURAL
        self._rest = SymmetricPencil(base.K + self._still * slope, slope)
        gen, conv = base.F, net.F_conv[keep]
        self._step_state = self._step.project(self._c_dt)      # V^T C~/dt
        self._step_gen, self._step_conv = self._step.project(gen), self._step.project(conv)
        self._rest_gen, self._rest_conv = self._rest.project(gen), self._rest.project(conv)

    def condensed(self, q: float, airspeed: float, ambient: float) -> Condensed:
        """The online stage at one parameter value: K~ and F~ (and recovery)."""
        h = convection_coefficient(airspeed)
        return self.affine.evaluate((1.0, h), (q, h * ambient))

    def steady(self, q: float, airspeed: float, ambient: float) -> np.ndarray:
        """``K~(u) T_p = F~``, through the steady pencil."""
        h = convection_coefficient(airspeed)
        return self._rest.solve_projected(
            h - self._still, q * self._rest_gen + (h * ambient) * self._rest_conv)

    def advance(self, state: np.ndarray, q: float, airspeed: float,
                ambient: float) -> np.ndarray:
        """``(C~/dt + K~(u)) T_p+ = C~/dt T_p + F~``, through the step's pencil."""
        h = convection_coefficient(airspeed)
        return self._step.solve_projected(
            h, self._step_state @ state + q * self._step_gen + (h * ambient) * self._step_conv)

    def expand(self, state: np.ndarray, q: float, airspeed: float,
               ambient: float) -> np.ndarray:
        """Every node's temperature: the eliminated ones recovered quasi-statically."""
        return self.condensed(q, airspeed, ambient).expand(state)

    def cell_temperature(self, state: np.ndarray, q: float, airspeed: float,
                         ambient: float) -> float:
        """Capacity-weighted mean over the cells, the eliminated ones recovered.

        The recovery is linear, ``T = G T_p + q Z_gen + h T_a Z_conv``
        (no solve on the exact path), so the mean is three dot products
        prepared offline.
        """
        h = convection_coefficient(airspeed)
        return float(self._mean_shape @ state + q * self._mean_gen
                     + (h * ambient) * self._mean_conv)

PackModel = FullPack | CondensedPack


@functools.cache
def full_pack() -> FullPack:
    """The full network's model, built once per process (offline data only)."""
    return FullPack()


@functools.cache
def condensed_pack() -> CondensedPack:
    """The condensed model, its offline stage done once per process."""
    return CondensedPack()


# -- what the temperature does to the cells ---------------------------------------------
def resistance_factor(temp_c: float) -> float:
    """R(T) / R(25 C), Arrhenius with ``ACTIVATION_ENERGY``."""
    return math.exp(K.ACTIVATION_ENERGY / K.GAS_CONSTANT
                    * (1.0 / (temp_c + ZERO_C) - 1.0 / K.T_REF))


def capacity_factor(temp_c: float) -> float:
    """Usable capacity at ``temp_c`` over the rated one (``CAPACITY_CURVE``)."""
    curve = K.CAPACITY_CURVE
    if temp_c <= curve[0][0]:
        return curve[0][1]
    for (t0, f0), (t1, f1) in itertools.pairwise(curve):
        if temp_c <= t1:
            return f0 + (f1 - f0) * (temp_c - t0) / (t1 - t0)
    return curve[-1][1]
