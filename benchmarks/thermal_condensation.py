"""Cost per step of the pack's full thermal network against its condensed stand-in.

The ``thermal_condensation`` section of ``benchmarks/run.py`` (issue 17, item
4). Both models step the same sequence of heat and airspeed values (a
deterministic walk over 1-8 W and 0-15 m/s, one value per 2 s thermal step,
from the steady state at 15 C): the full network (``thermal.FullPack``: K(u)
assembled and one direct solve of all its nodes per step) and the condensed
one (``thermal.CondensedPack``: the condensed step's operator, affine in the
convection coefficient, through a ``SymmetricPencil`` diagonalised offline:
two products of the kept size per step, no solve). Reported: the median seconds per
step of each over ``repeats`` passes, their ratio (target >= 10), the state
dimensions, the one-off offline cost of the condensation, and the largest
difference of the mean cell temperature on the sequence.
"""

from __future__ import annotations

import random
import statistics
import time
from typing import Any

TARGET = 10.0
SEED = 2034


def inputs(steps: int) -> list[tuple[float, float]]:
    """(heat W, airspeed m/s) per thermal step: a bounded random walk."""
    rng = random.Random(SEED)
    q, u = 3.0, 5.0
    out = []
    for _ in range(steps):
        q = min(8.0, max(1.0, q + rng.uniform(-1.0, 1.0)))
        u = min(15.0, max(0.0, u + rng.uniform(-2.0, 2.0)))
        out.append((q, u))
    return out


def _per_step(pack: Any, sequence: list[tuple[float, float]], ambient: float,
              repeats: int) -> tuple[float, list[float]]:
    """Median seconds per step over ``repeats`` passes, and the mean cell
    temperature after each step of the last pass."""
    times, temps = [], []
    for _ in range(repeats):
        state = pack.steady(*sequence[0], ambient)
        temps = []
        start = time.perf_counter()
        for q, u in sequence:
            state = pack.advance(state, q, u, ambient)
        times.append((time.perf_counter() - start) / len(sequence))
    state = pack.steady(*sequence[0], ambient)
    for q, u in sequence:
        state = pack.advance(state, q, u, ambient)
        temps.append(pack.cell_temperature(state, q, u, ambient))
    return statistics.median(times), temps


def measure(steps: int = 120, repeats: int = 5, ambient: float = 15.0) -> dict[str, Any]:
    from drone.thermal import CondensedPack, FullPack, build_network

    network = build_network()
    full = FullPack(network)
    start = time.perf_counter()
    condensed = CondensedPack(network)
    offline = time.perf_counter() - start
    sequence = inputs(steps)
    full_s, full_t = _per_step(full, sequence, ambient, repeats)
    cond_s, cond_t = _per_step(condensed, sequence, ambient, repeats)
    ratio = full_s / cond_s
    return {
        "full_nodes": full.dimension, "kept_nodes": condensed.dimension,
        "eliminated_nodes": full.dimension - condensed.dimension,
        "terms": {"K": condensed.affine.n_terms, "F": condensed.affine.n_loads},
        "path": condensed.affine.path,
        "steps": steps, "repeats": repeats, "step_s": 1.0 / _thermal_rate(),
        "full_step_s": full_s, "condensed_step_s": cond_s, "ratio": ratio,
        "offline_s": offline,
        "max_abs_cell_temp_diff_K": max(abs(a - b) for a, b in zip(full_t, cond_t, strict=True)),
        "target": TARGET, "target_met": ratio >= TARGET,
        "seeds": {"inputs": SEED},
    }


def _thermal_rate() -> float:
    from drone import constants

    return constants.THERMAL_RATE


def summary_lines(s: dict[str, Any]) -> list[str]:
    met = "  [target met]" if s["target_met"] else "  [TARGET MISSED]"
    return [f"thermal_condensation full network {s['full_nodes']} nodes "
            f"{s['full_step_s'] * 1e6:.1f} us/step, condensed {s['kept_nodes']} nodes "
            f"{s['condensed_step_s'] * 1e6:.1f} us/step: ratio {s['ratio']:.1f} "
            f"(target >= {s['target']:g}){met}",
            f"                    {s['terms']['K']} K terms, {s['terms']['F']} F terms, path "
            f"{s['path']}; offline {s['offline_s'] * 1e3:.1f} ms once; max |dT| of the "
            f"mean cell {s['max_abs_cell_temp_diff_K']:.3f} K over {s['steps']} steps"]
