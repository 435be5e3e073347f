"""Population-based search: CMA-ES over the box of numeric parameters, and the
uniform random baseline.

Robustness descent (``descent.py``) pays one simulation per dimension for
each finite-difference gradient; in a space of 40 numbers (20 pieces of two
input signals) a gradient costs 40 runs, and on the plateaus that
saturating inputs and mode logic make (the same robustness for most nearby
configurations) it learns nothing for them. CMA-ES needs no gradient: each
generation samples a population of about ``4 + 3 ln d`` configurations from
a Gaussian, ranks them by robustness, and moves and reshapes the Gaussian
towards the best; it learns the directions that matter from rankings alone.

The search space is treated as a box: one dimension per free numeric
parameter (a ``Float`` or an ``Int``; later one per control point of a
signal), each scaled to [0, 1], so one step size fits every dimension.
Other parameters (choices) are held at the incumbent. A point of the box is
put back into the space by :meth:`Space.repair`, so ordering constraints
hold and integers are whole.

The variant is the separable one (sep-CMA-ES, Ros and Hansen 2008): it
adapts only the diagonal of the covariance, one step size per dimension.
The full matrix has d(d+1)/2 entries, and its learning rate makes it take of
the order of d^2 generations to learn; a budget of a few hundred runs in 40
dimensions is about 20 generations, in which the full matrix stays close to
where it started, while the diagonal is learnt about d times faster. On the
Chasing Cars port (40 dimensions, 10 seeds of 300 runs) the separable
variant took the median simulations to falsify CC5 from 36.5 to 27.5 and
CC1's from 6 to 6 (``benchmarks/README.md``).

CMA-ES is restarted with a doubled population (IPOP) whenever a run stalls:
when its generations rank nothing (every configuration had the same
robustness, a plateau) :data:`FLAT` times in a row, when it has not improved
its best for a tenth of the budget (:data:`PATIENCE`), or when the library
itself says it has converged. So no run spends much more than a tenth of
the budget without progress.

:func:`sample_uniform` is the honest baseline: configurations drawn
uniformly and independently, as a benchmark's "random" column should be.

``cmaes`` and numpy are imported inside the functions that use them
(``layers.HEAVY_PACKAGES``); ``cmaes`` is the optional extra
``pytest-cpsprop[cmaes]``.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .descent import numeric
from .errors import CpsError
from .extras import CMAES_HINT, SEARCHES, cmaes_installed
from .space import Int, Signal

Observe = Callable[[Mapping[str, Any]], Any]   # config -> Judgement (counts the budget)
Found = tuple[dict[str, Any], Any]             # a violating config and its judgement
#: the runs of a batch of configurations made ahead (``Harness.prefetch``)
Prefetch = Callable[[Sequence[Mapping[str, Any]]], None]

#: uniform draws handed to ``prefetch`` at once: a batch large enough to keep
#: a few workers busy, small enough that little is run past a violation
CHUNK = 16

#: ``auto`` uses CMA-ES from this many free numeric dimensions on. Below it a
#: finite-difference gradient costs at most 12 runs, and robustness descent
#: lands on a narrow failure band in a few of them (the planted band of
#: ``benchmarks/run.py --only search_vs_random``, 4 dimensions); above it one
#: gradient costs a large share of a budget of a few hundred runs, and a
#: population method ranks as many configurations for the same price.
AUTO_DIMENSIONS = 13

#: a CMA-ES run that has not bettered its best for this share of the whole
#: budget (and at least :data:`MIN_PATIENCE` generations) is restarted
PATIENCE = 0.1
MIN_PATIENCE = 3

#: generations in a row that rank nothing (one robustness for all) before a restart
FLAT = 3

#: the initial step size, as a fraction of every range
SIGMA = 0.3

#: robustness stands in for infinity this way in CMA-ES's rankings
_HUGE = 1e300

class MissingExtra(CpsError):
    """An optional package a chosen search needs is not installed."""


def resolve(method: str, space: Any, free: Sequence[str]) -> tuple[str, str | None]:
    """The search a choice stands for, and a note when ``auto`` had to settle
    for less than it would pick.

    ``auto`` is CMA-ES from :data:`AUTO_DIMENSIONS` free numeric dimensions
    on, else Hypothesis with robustness descent; without the ``cmaes``
    package it stays with Hypothesis and says so. An explicit ``cmaes``
    without the package is an error naming the extra.
    """
    if method not in SEARCHES:
        raise CpsError(f"unknown search {method!r}; expected one of {', '.join(SEARCHES)}")
    if method == "cmaes":
        if not cmaes_installed():
            raise MissingExtra(CMAES_HINT)
        return method, None
    if method != "auto":
        return method, None
    dims = len(Box.of(space, free).axes)
    if dims < AUTO_DIMENSIONS:
        return "hypothesis", None
    if not cmaes_installed():
        return "hypothesis", (f"search='auto' would use CMA-ES in {dims} dimensions, but "
                              f"the package cmaes is not installed (pip install "
                              f"'pytest-cpsprop[cmaes]'): searched with Hypothesis")
    return "cmaes", None


@dataclass(frozen=True)
class Box:
    """The numeric dimensions of ``space`` among ``names``, each scaled to
    [0, 1]: one per Float or Int with a range, one per control point of a
    Signal (a signal of 20 points is 20 dimensions)."""

    space: Any
    names: tuple[str, ...]

    @classmethod
    def of(cls, space: Any, free: Sequence[str]) -> Box:
        signals = [n for n in free if isinstance(space[n], Signal)
                   and space[n].high > space[n].low]
        return cls(space, (*numeric(space, free), *signals))

    @property
    def axes(self) -> list[tuple[str, int | None]]:
        """Each dimension: its parameter, and the control point (None: a scalar)."""
        out: list[tuple[str, int | None]] = []
        for n in self.names:
            p = self.space[n]
            out.extend([(n, k) for k in range(p.size)] if isinstance(p, Signal)
                       else [(n, None)])
        return out

    def encode(self, config: Mapping[str, Any]) -> list[float]:
        out = []
        for n, k in self.axes:
            p = self.space[n]
            value = config[n] if k is None else config[n][k]
            out.append((float(value) - p.low) / (p.high - p.low))
        return out

    def decode(self, x: Sequence[float], base: Mapping[str, Any]) -> dict[str, Any]:
        """The point ``x`` with everything else taken from ``base``, repaired
        (a signal's dwell applied)."""
        config = dict(base)
        points: dict[str, list[float]] = {}
        for (n, k), u in zip(self.axes, x, strict=True):
            p = self.space[n]
            value = p.low + min(max(float(u), 0.0), 1.0) * (p.high - p.low)
            if k is not None:
                points.setdefault(n, []).append(value)
            else:
                config[n] = round(value) if isinstance(p, Int) else value
        config.update(points)
        return self.space.repair(config)


def minimize(space: Any, free: Sequence[str], incumbent: Mapping[str, Any],
             observe: Observe, budget: int, seed: int,
             incumbent_robustness: float = math.inf,
             prefetch: Prefetch | None = None) -> Found | None:
    """CMA-ES with restarts on robustness; spends at most ``budget`` runs and
    returns the first violation, or None.

    The first run starts at ``incumbent``, the best configuration the
    exploration found (on the Chasing Cars port, a start at the centre of the
    box instead took about three times as many runs on CC1:
    ``benchmarks/README.md``).
    Each restart doubles the population (IPOP), but
    never beyond a fifth of the runs left, so that a restart still has
    generations to learn in; the restarts start in turn from the best
    configuration seen (``incumbent`` until a better one) and from a uniform
    random point (a new basin). Choices stay as in ``incumbent``.

    Each generation is proposed whole before any of it is run, and handed
    to ``prefetch`` (``Harness.prefetch``: the runs made at once on worker
    processes where that pays); the runs are then asked for one by one, so
    the search is the same with a batch or without.
    """
    import numpy as np
    from cmaes import SepCMA

    box = Box.of(space, free)
    if not box.names or budget <= 0:
        return None
    rng = np.random.default_rng(seed)
    bounds = np.tile([0.0, 1.0], (len(box.axes), 1))
    best = _Best(box.encode(incumbent), _finite(incumbent_robustness))
    mean, population, left = np.array(best.x), 0, budget
    for restart in range(budget):        # ends with the budget, long before this
        # one draw, then clipped into the box: near a bound in many dimensions
        # almost no draw falls inside, and the library's default of 100
        # redraws costs about 10 ms a configuration (40 dimensions) for that
        opt = SepCMA(mean=mean, sigma=SIGMA, bounds=bounds, seed=seed + restart,
                     population_size=population or None, n_max_resampling=1)
        found, left = _run(opt, box, incumbent, observe, left, best,
                           patience=max(MIN_PATIENCE * opt.population_size,
                                        math.ceil(PATIENCE * budget)), prefetch=prefetch)
        if found is not None or left <= 0:
            return found
        default = 4 + math.floor(3 * math.log(len(box.axes)))
        population = max(default, min(2 * opt.population_size, left // 5))
        mean = np.array(best.x) if restart % 2 else rng.uniform(0.0, 1.0, len(box.axes))
    return None


@dataclass
class _Best:
    """The lowest-robustness point of the box seen over all restarts."""

    x: list[float]
    value: float


def _run(opt: Any, box: Box, base: Mapping[str, Any], observe: Observe,
         left: int, overall: _Best, patience: int,
         prefetch: Prefetch | None = None) -> tuple[Found | None, int]:
    """One CMA-ES run until it stalls (no better best in ``patience`` runs, a
    plateau, convergence) or the budget ends; (violation, runs left)."""
    best, stale, flat = math.inf, 0, 0
    while left > 0:
        told = []
        # the generation's points do not depend on one another's runs (tell
        # comes after all of them), so asking them all first changes nothing
        xs = [opt.ask() for _ in range(min(opt.population_size, left))]
        configs = [box.decode(x, base) for x in xs]
        if prefetch is not None:
            prefetch(configs)
        for x, config in zip(xs, configs, strict=True):
            judgement = observe(config)
            left -= 1
            if judgement.violated:
                return (config, judgement), left
            value = _finite(judgement.robustness)
            told.append((x, value))
            if value < overall.value:
                overall.x, overall.value = [float(u) for u in x], value
        if len(xs) < opt.population_size:   # the budget ended inside the generation
            return None, 0
        opt.tell(told)
        values = [v for _, v in told]
        if min(values) < best:
            best, stale = min(values), 0
        else:
            stale += len(values)
        flat = flat + 1 if max(values) == min(values) else 0
        if flat >= FLAT or stale >= patience or opt.should_stop():
            return None, left
    return None, left


def _finite(rho: float) -> float:
    if math.isnan(rho):
        return _HUGE
    return rho if math.isfinite(rho) else math.copysign(_HUGE, rho)


def sample_uniform(space: Any, free: Sequence[str], observe: Observe, budget: int,
                   seed: int, prefetch: Prefetch | None = None) -> Found | None:
    """Configurations drawn uniformly over the free parameters (the others at
    their defaults), independently; the first violation within ``budget``.
    Draws go ``CHUNK`` at a time to ``prefetch``, as a generation does."""
    fixed = {n: v for n, v in space.defaults().items() if n not in set(free)}
    rng = random.Random(seed)
    drawn = 0
    while drawn < budget:
        chunk = [space.sample(rng, fixed=fixed) for _ in range(min(CHUNK, budget - drawn))]
        drawn += len(chunk)
        if prefetch is not None:
            prefetch(chunk)
        for config in chunk:
            judgement = observe(config)
            if judgement.violated:
                return config, judgement
    return None
