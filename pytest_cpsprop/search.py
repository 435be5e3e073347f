"""Falsification on the surrogate, driven by Hypothesis.

Hypothesis draws configurations from the (reduced) space, each is simulated on
the property slice and judged by the oracle; ``hypothesis.target`` steers the
search towards low robustness, and the first violation is shrunk by
Hypothesis to a minimal configuration. Hypothesis's own example database is
not used: the plugin keeps a reviewable counterexample store instead, so a
run is reproduced from its seed alone.

Which search runs is the ``search`` choice (``--cps-search``, the marker's
``search=``): in many numeric dimensions CMA-ES takes over from Hypothesis
after its exploration (``population.py``), and ``random`` is the uniform
baseline that benchmarks compare against.

The best configuration seen so far (lowest robustness) is tracked outside
Hypothesis, so an interrupted search can still hand over what it found.

A seed's search depends on the seed, the space and Hypothesis's version, not
on the user's code: Hypothesis draws about one number in twenty from the
literals of the "local" modules loaded (the model, the conftest, an editable
install of this plugin), so editing any of them would change every seed's
search. Hypothesis has no setting for it; :func:`no_local_constants` empties
that pool while the plugin's searches run (its built-in constants stay).

Every configuration is simulated once per search: a configuration met again
(Hypothesis starts each of its runs from the simplest configuration, and
replays the shrunk one at the end) gets the judgement it had, and is not
counted again. ``Outcome.examples`` is the number of surrogate runs made,
and ``first_violation_run`` the index of the first one that violated; with
``shrink=False`` the search stops there (for benchmarks, which count
simulations to the first falsification).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import pytest_cpsprop.population as population

from .descent import Budget, descend_from, numeric, simplify
from .errors import RUN_STATE_ADVICE, CpsError, SimulationError
from .oracle import Judgement


class _Violation(Exception):
    """Raised inside the Hypothesis test so that Hypothesis shrinks the example."""

    def __init__(self, config: Mapping[str, Any], robustness: float) -> None:
        super().__init__(f"robustness {robustness:.6g}")
        self.config = dict(config)
        self.robustness = robustness


@dataclass
class Outcome:
    """What one search found."""

    examples: int = 0
    seconds: float = 0.0
    counterexample: dict[str, Any] | None = None
    robustness: float | None = None           # of the counterexample, or the minimum seen
    best_config: dict[str, Any] | None = None
    best_robustness: float = math.inf
    first_violation_s: float | None = None
    violations: list[tuple[dict[str, Any], float]] = field(default_factory=list)
    #: the satisfying configurations of lowest robustness, lowest first: the
    #: near misses a surrogate verdict is least sure of (``transference.py``)
    near: list[tuple[float, dict[str, Any]]] = field(default_factory=list)
    crash: SimulationError | CpsError | None = None
    interrupted: bool = False
    #: 1-based index of the first surrogate run that violated, or None
    first_violation_run: int | None = None

    @property
    def search_runs(self) -> int:
        """Surrogate runs up to the first violation (all of them without one)."""
        return self.first_violation_run or self.examples

    @property
    def shrink_runs(self) -> int:
        """Surrogate runs after the first violation: shrinking, simplifying."""
        return self.examples - self.search_runs


ProgressFn = Callable[[int, float], None]

#: Examples of the first Hypothesis phase: enough for a few distinct starting
#: points of robustness descent, few enough that a narrow failure region is
#: reached by descent long before sampling would stumble on it.
EXPLORE = 10


#: Hypothesis rounds in a row that may find no configuration not met before,
#: before the search takes the space as exhausted
STALE = 3


class Search:
    """Search the surrogate of one property for a violating configuration."""

    def __init__(self, *, space: Any, free: tuple[str, ...], evaluate: Callable,
                 seed: int, max_examples: int, progress: ProgressFn | None = None,
                 shrink: bool = True, method: str = "auto",
                 prefetch: Callable[[Sequence[Mapping[str, Any]]], None] | None = None
                 ) -> None:
        self.space = space
        self.shrink = shrink
        #: makes a proposed batch's runs ahead where that pays (``Harness.prefetch``)
        self.prefetch = prefetch
        # the search this one is ("auto" resolved), and why auto settled, if it did
        self.method, self.note = population.resolve(method, space, free)
        self.free = free
        self.evaluate = evaluate          # config -> Judgement (runs the surrogate)
        self.seed = seed
        self.max_examples = max_examples
        self.progress = progress
        self.outcome = Outcome()
        self._starts: list[tuple[dict[str, Any], float]] = []  # lowest robustness seen
        self._seen: dict[tuple, Any] = {}   # config key -> its judgement (arrays dropped)
        self.limit = max_examples           # surrogate runs this search may make

    def _fixed(self) -> dict[str, Any]:
        defaults = self.space.defaults()
        return {n: v for n, v in defaults.items() if n not in self.free}

    def _observe(self, config: Mapping[str, Any]):
        key = config_key(config)
        known = self._seen.get(key)
        if isinstance(known, (SimulationError, CpsError)):
            raise known         # a run that failed fails again, without running
        if known is not None:   # simulated already in this search: not run again
            return known
        out = self.outcome
        out.examples += 1
        try:
            judgement = self.evaluate(config)
        except (SimulationError, CpsError) as exc:
            # kept, so that Hypothesis's replay of the failing example meets the
            # same fault even once the budget is spent (a replay that is
            # rejected instead would pass, and look like a flaky simulator)
            self._seen[key] = exc
            raise
        self._seen[key] = _light(judgement)
        rho = judgement.robustness
        if judgement.violated and out.first_violation_run is None:
            out.first_violation_run = out.examples
        if rho < out.best_robustness:
            out.best_robustness = rho
            out.best_config = dict(config)
        self._starts = sorted([*self._starts, (dict(config), rho)],
                              key=lambda s: s[1])[:3]
        if rho >= 0:
            keep_near(out.near, rho, config)
        if self.progress is not None:
            self.progress(out.examples, out.best_robustness)
        return judgement

    def judgement_of(self, config: Mapping[str, Any]) -> Any:
        """The judgement this search made of ``config`` (None if it never ran
        it, or its run failed)."""
        known = self._seen.get(config_key(config))
        return None if isinstance(known, (SimulationError, CpsError)) else known

    def _settings(self, max_examples: int):
        from hypothesis import HealthCheck, Phase, Verbosity, settings

        # No explain phase: it traces every line of the simulation while
        # shrinking (about 15x slower here) to annotate a traceback nobody sees.
        phases = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target]
        if self.shrink:
            phases.append(Phase.shrink)
        return settings(max_examples=max_examples, deadline=None, database=None,
                        phases=phases,
                        verbosity=Verbosity.quiet, print_blob=False,
                        report_multiple_bugs=False,
                        suppress_health_check=list(HealthCheck))

    def _probe(self, budget: int, seed_value: int, on_run: Callable) -> Callable[[], None]:
        """A Hypothesis test over the space that judges each configuration,
        steers by robustness, and hands the result to ``on_run``."""
        from hypothesis import given, reject, seed, target

        @seed(seed_value)
        @self._settings(budget)
        @given(self.space.strategy(fixed=self._fixed()))
        def probe(config):
            if self.outcome.examples >= self.limit and config_key(config) not in self._seen:
                reject()   # the budget is spent: no new run
            judgement = self._observe(config)
            target(-judgement.robustness, label="negated robustness")
            # guards as secondary targets, each side on its own: the search
            # visits both sides of every decision robustness cannot see
            for name, margin in judgement.guards.items():
                if math.isfinite(margin):
                    side = "above" if margin >= 0 else "below"
                    target(-abs(margin), label=f"closeness to {name} from {side}")
            on_run(config, judgement)

        return probe

    def falsify(self) -> Outcome:
        """Find and shrink one violation; stop at the first one.

        ``search="hypothesis"``: three phases share the budget: Hypothesis
        explores (``EXPLORE`` examples), robustness descent starts from the
        lowest-robustness configurations seen (up to half the budget), and
        Hypothesis goes on with the rest, targeting low robustness. A violation found by
        Hypothesis is shrunk by Hypothesis; one found by descent is simplified
        by :func:`~pytest_cpsprop.descent.simplify`.

        ``search="cmaes"``: Hypothesis explores, then CMA-ES with restarts
        starts from the best configuration seen and has the rest of the
        budget (``population.py``). ``search="random"``: uniform sampling
        alone, the baseline. A violation either finds is simplified.
        """
        started = time.perf_counter()
        out = self.outcome
        try:
            if self.method == "random":
                self._population()
                return out
            first = min(self.max_examples, EXPLORE)
            if self._hypothesis(first, self.seed) or out.crash is not None:
                return out
            if self.method == "cmaes":
                self._population()
                return out
            if self._descent(self.max_examples // 2 - out.examples):
                return out
            # Hypothesis goes on until the budget is spent in runs: a round
            # that met configurations again (each starts from the simplest)
            # leaves budget for the next, until STALE rounds in a row find
            # nothing new (a small space is exhausted)
            round_seed, stale = self.seed + 1, 0
            while (rest := self.max_examples - out.examples) > 0 and stale < STALE:
                before = out.examples
                # one more call than runs left: the round's first configuration,
                # the simplest, was run by the first round
                if self._hypothesis(rest + 1, round_seed) or out.crash is not None:
                    break
                stale = stale + 1 if out.examples == before else 0
                round_seed += 1
            return out
        finally:
            out.seconds = time.perf_counter() - started
            if out.counterexample is None and out.robustness is None:
                out.robustness = out.best_robustness if out.examples else None

    def _hypothesis(self, budget: int, seed_value: int) -> bool:
        """One Hypothesis run; True when it found (and shrank) a violation."""
        last: dict[str, Any] = {}

        def on_run(config, judgement):
            if judgement.violated:
                last["first"] = judgement.first_violation_s
                raise _Violation(config, judgement.robustness)

        probe = self._probe(budget, seed_value, on_run)

        out = self.outcome
        try:
            with no_local_constants():
                probe()
        except _Violation as v:
            out.counterexample = v.config
            out.robustness = v.robustness
            out.first_violation_s = last.get("first")
            return True
        except (SimulationError, CpsError) as exc:
            out.crash = exc
        except KeyboardInterrupt:
            out.interrupted = True
            raise
        except Exception as exc:
            _reraise_flaky(exc, out)
        return False

    def _descent(self, budget: int) -> bool:
        """Robustness descent from the best starts; True when it found a violation."""
        names = numeric(self.space, self.free)
        if budget <= 0 or not names or not self._starts:
            return False
        allowance = Budget(budget)
        found = descend_from(self.space, names, list(self._starts), self._observe,
                             allowance)
        if found is None:
            return False
        config, judgement = found
        if self.shrink:
            config, judgement = simplify(self.space, self.free, config, judgement,
                                         self._observe, Budget(max(allowance.left, 20)))
        out = self.outcome
        out.counterexample = dict(config)
        out.robustness = judgement.robustness
        out.first_violation_s = judgement.first_violation_s
        return True

    def _population(self) -> bool:
        """CMA-ES from the best configuration seen, or uniform sampling, for the
        rest of the budget (``population.py``); True when it found a violation,
        which is then simplified like one found by descent."""
        out, left = self.outcome, self.max_examples - self.outcome.examples
        try:
            if self.method == "random":
                found = population.sample_uniform(self.space, self.free, self._observe,
                                                  left, self.seed, self.prefetch)
            else:
                incumbent = out.best_config or self.space.defaults()
                found = population.minimize(self.space, self.free, incumbent,
                                            self._observe, left, self.seed,
                                            out.best_robustness, self.prefetch)
            if found is None:
                return False
            config, judgement = found
            if self.shrink:
                config, judgement = simplify(self.space, self.free, config, judgement,
                                             self._observe, Budget(20))
        except (SimulationError, CpsError) as exc:
            out.crash = exc
            return False
        out.counterexample = dict(config)
        out.robustness = judgement.robustness
        out.first_violation_s = judgement.first_violation_s
        return True

    def campaign(self, runs: int) -> Outcome:
        """Keep searching past the first violation; collect distinct violations.

        An interrupt ends the campaign early but keeps what it collected, so
        the table and figures can still be written.
        """
        started = time.perf_counter()
        seen: set[tuple] = set()
        self.limit = runs

        def on_run(config, judgement):
            key = config_key(config)
            if judgement.violated and key not in seen:
                seen.add(key)
                self.outcome.violations.append((dict(config), judgement.robustness))

        out = self.outcome
        round_seed, stale = self.seed, 0
        try:
            # rounds until the runs are made, as in falsify: a round after the
            # first meets its simplest configuration again
            while (rest := runs - out.examples) > 0 and stale < STALE:
                before = out.examples
                extra = 0 if round_seed == self.seed else 1
                with no_local_constants():
                    self._probe(rest + extra, round_seed, on_run)()
                stale = stale + 1 if out.examples == before else 0
                round_seed += 1
        except (SimulationError, CpsError) as exc:
            out.crash = exc
        except KeyboardInterrupt:
            out.interrupted = True
        finally:
            out.seconds = time.perf_counter() - started
        return out


@contextlib.contextmanager
def no_local_constants() -> Iterator[None]:
    """Hypothesis without the constants it collects from local modules.

    Hypothesis (6.13x and later) sometimes draws a number from the literals
    of every loaded module outside site-packages and the standard library
    (``hypothesis.internal.conjecture.providers._get_local_constants``); how
    many there are shifts its random stream, so an edit to a model changes
    the search of every seed. There is no public switch (the alternative,
    a backend of our own, would change how the engine generates and shrinks),
    so the pool is replaced by an empty one for the duration of a search,
    with the cache of constants cleared on both sides. Where Hypothesis
    keeps no such pool the block runs unchanged.
    """
    try:
        from hypothesis.internal.conjecture import providers

        getter = providers._get_local_constants
        cache = providers.CONSTANTS_CACHE.cache
        empty = providers.Constants()
    except (ImportError, AttributeError):   # another Hypothesis: nothing to switch off
        yield
        return
    providers._get_local_constants = lambda: empty
    cache.clear()
    try:
        yield
    finally:
        providers._get_local_constants = getter
        cache.clear()


#: near misses kept per search: more than any escalation budget needs
NEAR = 64


def keep_near(near: list[tuple[float, dict[str, Any]]], rho: float,
              config: Mapping[str, Any]) -> None:
    """Insert ``config`` in order of ``rho`` (lowest first), once per distinct
    configuration, keeping at most ``NEAR``."""
    if len(near) >= NEAR and rho >= near[-1][0]:
        return
    # the same configuration has the same robustness: compare keys only there
    if any(r == rho for r, _ in near):
        key = config_key(config)
        if any(r == rho and config_key(c) == key for r, c in near):
            return
    i = next((k for k, (r, _) in enumerate(near) if r > rho), len(near))
    near.insert(i, (rho, dict(config)))
    del near[NEAR:]


def _light(judgement: Any) -> Any:
    """A judgement without its robustness arrays, to keep for a configuration
    met again (the search reads only the numbers)."""
    if isinstance(judgement, Judgement):
        return dataclasses.replace(judgement, signal=None, body=None)
    return judgement   # a test's stand-in judgement: kept as it is


def config_key(config: Mapping[str, Any]) -> tuple[Any, ...]:
    return tuple(sorted((k, _rounded(v)) for k, v in config.items()))


def _rounded(v: Any) -> Any:
    """Configurations that differ below print precision are the same violation
    (a signal's list of control points compares point by point)."""
    if isinstance(v, (list, tuple)):
        return tuple(_rounded(x) for x in v)
    return round(v, 9) if isinstance(v, float) else v


def _reraise_flaky(exc: Exception, out: Outcome) -> None:
    """Hypothesis says Flaky when a failing example passes on replay."""
    from hypothesis.errors import Flaky

    if isinstance(exc, Flaky) or type(exc).__name__ in {"FlakyFailure", "FlakyReplay"}:
        config = out.best_config or {}
        raise CpsError(
            "the surrogate is not deterministic: a configuration that violated the "
            f"property passed when Hypothesis ran it again; {RUN_STATE_ADVICE}. Last "
            f"lowest-robustness config: {config}") from None
    raise exc
