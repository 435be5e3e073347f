"""Checking one stl test: replay, search, escalate, conform.

This is the pipeline of the method, for one property of one system:

1. the slice of the system for the property (cyber reduction, with the
   system's reduced stand-ins: physical reduction);
2. replay of the stored counterexamples of this test on the surrogate, so a
   controller patch meets every bug found before;
3. a Hypothesis search of the reduced configuration space on the surrogate,
   shrinking the first violation;
4. escalation of the counterexample to the full model;
5. under ``--cps-full``, a conformance sample where the surrogate is satisfied.

It returns a plain :class:`~pytest_cpsprop.results.CpsResult` plus the store
entries to write; the plugin turns that into test outcomes and reports.
Simulations are always long enough for the property's future horizon past
the mission: unbounded future operators range over the mission duration.
"""

from __future__ import annotations

import random
import time
import zlib
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from . import results as R
from . import store as S
from .errors import CpsError, SimulationError, SpaceError
from .system import FULL, SURROGATE, Schedule


@dataclass
class Checked:
    result: R.CpsResult
    entries: list[dict[str, Any]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    error: BaseException | None = None
    interrupted: bool = False


def search_seed(seed: int, nodeid: str) -> int:
    """A per-test seed that is the same in every process (unlike ``hash``)."""
    return zlib.crc32(f"{seed}:{nodeid}".encode())


class Checker:
    """Runs the pipeline for one test; every simulation goes through here."""

    def __init__(self, *, nodeid: str, spec: Any, system: Any, settings: Any,
                 store: S.Store, progress: Callable[[int, float], None] | None = None) -> None:
        from .oracle import Oracle
        from .stl import as_property

        self.nodeid = nodeid
        self.spec = spec
        self.system = system
        self.settings = settings
        self.store = store
        self.progress = progress
        self.property = as_property(spec.property)
        self.slice = system.slice(self.property)
        self.judged = self.property.bounded(system.duration)
        self.seconds = system.run_length(self.property)
        self.oracle = Oracle(self.judged, system.period, self.slice.property_params,
                             settings.stl_backend)
        self.seed = search_seed(settings.seed, nodeid)
        self.timeout = settings.pick("full_timeout", spec.full_timeout)
        self.notes: list[str] = []
        self.last_full_trace = None
        self.result = R.CpsResult(
            nodeid=nodeid, property=spec.property, name=spec.name, system=system.name,
            slice=R.SliceInfo.from_slice(self.slice), seed=settings.seed,
            test_seed=self.seed,
            backend=self.oracle.backend, profile=settings.profile)
        self.result.budget = settings.campaign or self.budget()
        self.surrogate_seconds = 0.0
        # the search runs the slice thousands of times: schedule it once
        rate = float(system.sample_rate)
        self._schedules = {SURROGATE: Schedule(self.slice.components, rate),
                           FULL: Schedule(system.components, rate)}

    # -- the two fidelities ---------------------------------------------------
    def run_surrogate(self, config: Mapping[str, Any], *, everything: bool = False):
        """The slice on ``config``; only the property's signals are recorded unless
        ``everything`` (artifacts, campaign margins) asks for all of them."""
        from .system import SURROGATE

        record = None if everything else self.slice.property_signals
        return self._schedules[SURROGATE].run(
            self.system.space.complete(config), seconds=self.seconds, fidelity=SURROGATE,
            record=record)

    def judge_surrogate(self, config: Mapping[str, Any]):
        started = time.perf_counter()
        try:
            return self.oracle.judge(self.run_surrogate(config))
        finally:
            self.surrogate_seconds += time.perf_counter() - started

    def run_full(self, config: Mapping[str, Any]):
        from .system import FULL

        self.last_full_trace = None
        trace = self._schedules[FULL].run(
            self.system.space.complete(config), seconds=self.seconds, fidelity=FULL,
            timeout=self.timeout)
        self.last_full_trace = trace  # kept for the counterexample's artifacts
        return trace

    # -- the pipeline -----------------------------------------------------------
    def budget(self) -> int:
        s = self.settings
        n = s.pick("max_examples", self.spec.max_examples) or 100
        return n * s.full_factor if s.full else n

    def check(self) -> Checked:
        out = Checked(self.result)
        res = self.result
        try:
            cex = self._replay(out)
            if self.settings.campaign:
                # A campaign measures the space: it runs whatever the replay found,
                # and escalates its own violations itself.
                if self._campaign(out):
                    cex = None
            elif cex is None:
                cex = self._search(out)
            if not out.interrupted:
                self._verify_skipping(cex or self.best_so_far()[0])
            if cex is not None:
                self._escalate(cex, out, interrupted=out.interrupted)
            elif self.settings.full and not res.violated:
                self._conform(out)
        except (SimulationError, CpsError) as exc:
            res.error = str(exc)
            out.error = exc
            config = getattr(exc, "config", None)
            if config:
                out.entries.append(S.new_entry(self.spec.property, config, S.CRASH,
                                               reason=str(exc)))
        finally:
            if res.surrogate is not None:
                res.surrogate.seconds = self.surrogate_seconds
        return out

    def _replay(self, out: Checked) -> dict[str, Any] | None:
        loaded = self.store.load(self.nodeid, self.spec.property)
        out.problems.extend(loaded.problems)
        failing = None
        for entry in loaded.entries:
            previous = entry.get("status", "failing")
            try:
                config = self.system.space.adapt(entry["config"])
            except SpaceError as exc:
                self.result.replays.append(R.Replay(entry["key"], entry["config"],
                                                    "unfit", None, previous))
                out.problems.append(f"store entry {entry['key']} of {self.nodeid} no "
                                    f"longer fits the space: {exc}")
                continue
            judgement = self.judge_surrogate(config)
            status = R.STILL_FAILING if judgement.violated else R.FIXED
            if judgement.violated and previous == R.FIXED:
                status = "regressed"
            self.result.replays.append(R.Replay(entry["key"], config, status,
                                                judgement.robustness, previous))
            new_status = "fixed" if status == R.FIXED else "failing"
            if new_status != previous:  # rewrite a committed store only when news
                out.entries.append({"key": entry["key"], "property": entry["property"],
                                    "config": entry["config"], "status": new_status,
                                    "status_changed": S.now(),
                                    "replay_robustness": judgement.robustness})
            if judgement.violated and failing is None:
                failing = config
                self.result.surrogate = R.Verdict(
                    R.VIOLATED, robustness=judgement.robustness,
                    first_violation_s=judgement.first_violation_s,
                    reason=f"stored counterexample {entry['key']} still fails")
        return failing

    def _search(self, out: Checked) -> dict[str, Any] | None:
        from .search import Search

        search = Search(space=self.system.space, free=self.slice.params,
                        evaluate=self.judge_surrogate, seed=self.seed,
                        max_examples=self.budget(), progress=self.progress)
        self._search_obj = search
        outcome = search.falsify()
        res = self.result
        res.examples = outcome.examples
        res.best_robustness = outcome.best_robustness if outcome.examples else None
        if outcome.crash is not None:
            raise outcome.crash
        if outcome.counterexample is None:
            res.surrogate = R.Verdict(R.SATISFIED, robustness=outcome.robustness)
            return None
        res.surrogate = R.Verdict(R.VIOLATED, robustness=outcome.robustness,
                                  first_violation_s=outcome.first_violation_s)
        return outcome.counterexample

    def _verify_skipping(self, config: Mapping[str, Any] | None) -> None:
        """The surrogate skips ahead only where its components say nothing
        happens (``skipping.py``); one run of the configuration that decides
        the verdict, stepped every tick, checks that they said it truly."""
        from .skipping import verify

        if config is None:
            return
        problem = verify(self._schedules[SURROGATE], self.system.space.complete(config),
                         self.seconds, SURROGATE)
        if problem is not None:
            raise SimulationError(problem, config=dict(config))

    def best_so_far(self) -> tuple[dict[str, Any] | None, float | None]:
        search = getattr(self, "_search_obj", None)
        if search is None or search.outcome.best_config is None:
            return None, None
        return search.outcome.best_config, search.outcome.best_robustness

    def _escalate(self, cex: dict[str, Any], out: Checked, interrupted: bool = False) -> None:
        res = self.result
        res.counterexample = dict(cex)
        res.full = self._full_verdict(cex, interrupted)
        if self.settings.artifacts is not None:
            self._write_artifacts(cex)
        out.entries.append(self._entry(cex, res.surrogate.robustness, res.full))

    def _full_verdict(self, cex: Mapping[str, Any], interrupted: bool = False) -> R.Verdict:
        from .escalation import escalate

        if interrupted:
            return R.Verdict(R.SKIPPED, reason="interrupted (Ctrl-C)")
        if self.settings.no_escalate:
            return R.Verdict(R.SKIPPED, reason="--cps-no-escalate")
        if not self.spec.escalate:
            return R.Verdict(R.SKIPPED, reason="escalate=False on the marker")
        return escalate(self.run_full, self.oracle.judge, cex, self.timeout)

    def _entry(self, cex: Mapping[str, Any], surrogate: float | None,
               full: R.Verdict) -> dict[str, Any]:
        kind = {R.CONFIRMED: S.CONFIRMED, R.NOT_REPRODUCED: S.MISMATCH,
                R.SKIPPED: S.SURROGATE_ONLY}.get(full.verdict, S.FULL_FAULT)
        return S.new_entry(self.spec.property, cex, kind, surrogate=surrogate,
                           full=full.verdict, full_robustness=full.robustness,
                           reason=full.reason)

    def conformance_configs(self, n: int) -> list[dict[str, Any]]:
        """Boundary-biased and uniform configurations of the whole space.

        The whole space, not only the slice's parameters: the point is to
        check that what the slice dropped really does not matter.
        """
        rng = random.Random(self.seed ^ 0x5EED)
        half = n // 2
        return [self.system.space.sample(rng, boundary=0.5) for _ in range(half)] + \
               [self.system.space.sample(rng) for _ in range(n - half)]

    def _conform(self, out: Checked) -> None:
        from .escalation import conformance

        n = self.settings.pick("conformance", self.spec.conformance)
        if n <= 0:
            return
        configs = self.conformance_configs(n)
        for config in configs:  # nightly: the skipping surrogate is checked on each
            self._verify_skipping(config)
        report = conformance(configs, self.judge_surrogate, self.run_full,
                             self.oracle.judge, self.timeout)
        res = self.result
        res.agreement = {k: report[k] for k in
                         ("configs", "agree", "rate", "missed", "faults")}
        for row in report["missed"]:
            out.entries.append(S.new_entry(self.spec.property, row["config"], S.MISSED,
                                           surrogate=row["surrogate"], full=R.CONFIRMED,
                                           full_robustness=row["full"]))
        # A sampled configuration the surrogate itself violates is a violation the
        # search missed: it is a counterexample like any other.
        found = [r for r in report["judged"] if r["surrogate"] < 0]
        if found:
            row = found[0]
            res.surrogate = R.Verdict(R.VIOLATED, robustness=row["surrogate"],
                                      reason="found by the conformance sample")
            self._escalate(row["config"], out)

    # -- campaign mode ------------------------------------------------------------
    def _campaign(self, out: Checked) -> bool:
        """Run the campaign budget, keep every point, escalate every violation.

        Returns whether the campaign found a violation.
        """
        from .search import Search

        points: list[dict[str, Any]] = []

        def evaluate(config):
            trace = self.run_surrogate(config, everything=bool(self.system.margins))
            judgement = self.oracle.judge(trace)
            point = {"config": dict(config), "robustness": judgement.robustness,
                     "violated": judgement.violated}
            for name, fn in self.system.margins.items():
                point[name] = float(fn(config, trace))
            points.append(point)
            return judgement

        search = Search(space=self.system.space, free=self.slice.params, evaluate=evaluate,
                        seed=self.seed, max_examples=self.settings.campaign,
                        progress=self.progress)
        self._search_obj = search
        started = time.perf_counter()
        outcome = search.campaign(self.settings.campaign)
        self.surrogate_seconds += time.perf_counter() - started
        res = self.result
        res.examples = outcome.examples
        distinct = outcome.violations
        res.distinct = [{"config": c, "robustness": r} for c, r in distinct]
        res.campaign = {"runs": outcome.examples, "violations": len(distinct),
                        "rate": len(distinct) / outcome.examples if outcome.examples else 0.0,
                        "interrupted": outcome.interrupted,
                        "margins": list(self.system.margins)}
        self._write_campaign(points)
        if outcome.interrupted:
            out.interrupted = True
        if outcome.crash is not None:
            raise outcome.crash
        if not distinct:
            if res.surrogate is None:  # a failing replay keeps its verdict
                res.surrogate = R.Verdict(R.SATISFIED, robustness=outcome.best_robustness)
            return False
        # Every distinct violation goes to the full model and into the store, so
        # a crashing or hanging full model loses none of them.
        judged = []
        for config, rho in sorted(distinct, key=lambda v: v[1]):
            full = self._full_verdict(config, out.interrupted)
            out.entries.append(self._entry(config, rho, full))
            judged.append((config, rho, full))
        res.distinct = [{"config": c, "robustness": r, "full": f.verdict,
                         "reason": f.reason} for c, r, f in judged]
        confirmed = [j for j in judged if j[2].verdict == R.CONFIRMED]
        config, rho, full = (confirmed or judged)[0]
        res.surrogate = R.Verdict(R.VIOLATED, robustness=rho,
                                  reason=f"worst of {len(distinct)} distinct violations")
        res.counterexample, res.full = dict(config), full
        if self.settings.artifacts is not None:
            if full.verdict != R.SKIPPED:
                try:  # the trace for the artifacts of the one shown
                    self.run_full(config)
                except CpsError:
                    self.last_full_trace = None
            self._write_artifacts(config)
        return True

    def _write_campaign(self, points: list[dict[str, Any]]) -> None:
        import csv

        from . import artifacts as A

        root = self.settings.artifacts or (self.settings.store.parent / "artifacts")
        where = A.folder(root, self.nodeid)
        names = list(self.system.margins) or [p for p in self.slice.params
                                              if _numeric(self.system.space, p)][:2]
        table = where / "campaign.csv"
        params = list(self.system.space.names)
        with open(table, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(["run", "violated", "robustness", *self.system.margins, *params])
            for i, p in enumerate(points):
                writer.writerow([i + 1, int(p["violated"]), f"{p['robustness']:.9g}",
                                 *(f"{p[m]:.9g}" for m in self.system.margins),
                                 *(p["config"][k] for k in params)])
        self.result.artifacts.append(str(table))
        if len(names) < 2 or not points:
            return
        if not A.have_matplotlib():
            self.notes.append("plots skipped: matplotlib is not installed (pip install "
                              "'pytest-cpsprop[plots]')")
            return
        for p in points:
            for n in names:
                p.setdefault(n, p["config"].get(n))
        self.result.artifacts.append(A.plot_margins(
            where / "margins.png", points, names[:2],
            f"{self.spec.label}: {self.result.campaign['violations']}/{len(points)} "
            f"violated"))

    # -- artifacts ----------------------------------------------------------------
    def _write_artifacts(self, cex: dict[str, Any]) -> None:
        from . import artifacts as A

        where = A.folder(self.settings.artifacts, self.nodeid)
        res = self.result
        files = [A.write_config(where / "counterexample.yaml", self.system.space.complete(cex),
                                header=f"{self.nodeid}: {self.spec.property}")]
        sur = self.run_surrogate(cex, everything=True)
        sur_j = self.oracle.judge(sur)
        signals = list(self.slice.property_signals)
        files += A.write_trace(where / "surrogate", sur, sur_j.body if sur_j.body is not None
                               else sur_j.signal)
        runs = [("surrogate", sur, sur_j.body if sur_j.body is not None else sur_j.signal,
                 sur_j.first_violation_s)]
        full = getattr(self, "last_full_trace", None)
        if full is not None:
            full_j = self.oracle.judge(full)
            rho = full_j.body if full_j.body is not None else full_j.signal
            files += A.write_trace(where / "full", full, rho)
            runs.append(("full", full, rho, full_j.first_violation_s))
        if A.have_matplotlib():
            files += A.plot_counterexample(where / "counterexample.png", self.spec.property,
                                           signals, runs)
        else:
            self.notes.append("plots skipped: matplotlib is not installed (pip install "
                              "'pytest-cpsprop[plots]')")
        res.artifacts.extend(files)


def _numeric(space: Any, name: str) -> bool:
    from .space import Choice

    return not isinstance(space[name], Choice)
