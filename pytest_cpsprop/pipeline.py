"""Checking one property of one system: the pipeline, top to bottom.

    request ─► Harness (slice, oracle, schedules)
            ─► replay      stored counterexamples, on the surrogate   (replay.py)
            ─► search      Hypothesis + robustness descent, shrinking  (search.py)
               or campaign every distinct violation                    (campaign.py)
            ─► escalate    the counterexample on the full model        (escalation.py)
            ─► conform     --cps-full: a sample on both fidelities     (conformance.py)
            ─► Checked     result, store entries, problems             (results.py)

Each stage takes the :class:`~pytest_cpsprop.harness.Harness` and returns a
typed record; this module only decides which stage runs next and folds what
each returned into one :class:`~pytest_cpsprop.results.CpsResult`. It never
writes the store: it returns the entries, and its caller records them (the
xdist controller in a pytest run, :func:`pytest_cpsprop.check` elsewhere).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest_cpsprop.conformance as conformance
import pytest_cpsprop.evidence as evidence

from .campaign import run_campaign
from .errors import CpsError
from .escalation import FullRun, escalate
from .executor import Executor
from .harness import Harness
from .outcomes import EntryKind, Fidelity, FullVerdict, RunVerdict, entry_kind
from .replay import replay
from .results import CpsResult, SliceInfo, Verdict
from .search import Search
from .store import Store, entry_key, new_entry
from .system import System
from .transference import Margin, escalate_near, learn_pair

Progress = Callable[[int, float], None]


@dataclass(frozen=True)
class CheckRequest:
    """Everything one check needs, resolved (a marker and the options, or the
    keywords of :func:`pytest_cpsprop.check`)."""

    nodeid: str
    formula: str
    system: System
    name: str | None = None
    budget: int = 100                  # surrogate examples of the search
    seed: int = 0                      # the run's seed; each test derives its own
    profile: str = "default"           # "full" under --cps-full
    conformance: int = 0               # configurations of the conformance sample
    campaign: int | None = None        # examples of a campaign, or None
    skip_full: str | None = None       # why the full model is not run, or None
    near_budget: int = 3               # near misses the full model may be asked about
    margin: float | None = None        # a transference margin δ set by the user
    full_timeout: float = 300.0
    stl_backend: str = "auto"
    search: str = "auto"               # hypothesis, cmaes, random, or auto by dimension
    artifacts: Path | None = None      # where counterexample files go, or None
    campaign_root: Path | None = None  # where a campaign's table goes without artifacts
    shrink: bool = True                # False: stop at the first violation, unshrunk
    horizon: str = "extend"            # a horizon past the mission: "extend" or "truncate"

    @property
    def label(self) -> str:
        return self.name or self.formula

    @property
    def test_seed(self) -> int:
        return search_seed(self.seed, self.nodeid)


@dataclass
class Checked:
    """What a check returns: the result, and what its caller should do with it."""

    result: CpsResult
    entries: list[dict[str, Any]] = field(default_factory=list)  # for the store
    problems: list[str] = field(default_factory=list)            # warnings to show
    margins: dict[str, Any] = field(default_factory=dict)        # learned δ, for the store
    notes: list[str] = field(default_factory=list)               # summary notes
    error: BaseException | None = None
    interrupted: bool = False


def search_seed(seed: int, nodeid: str) -> int:
    """A per-test seed that is the same in every process (unlike ``hash``)."""
    return zlib.crc32(f"{seed}:{nodeid}".encode())


class Pipeline:
    """One check in progress: the harness, the result being built, the search
    (so that an interrupt can hand over its best configuration)."""

    def __init__(self, request: CheckRequest, store: Store | None,
                 progress: Progress | None = None, executor: Executor | None = None) -> None:
        self.request = request
        self.store = store
        self.progress = progress
        self.harness = Harness(request.system, request.formula,
                               stl_backend=request.stl_backend,
                               full_timeout=request.full_timeout, executor=executor,
                               horizon=request.horizon)
        self.search: Search | None = None
        self.stored_keys: set[str] = set()   # entries the store already holds
        self.margin = Margin(fixed=request.margin)   # the stored one, once replay loads it
        self.guard_margins: dict[str, Margin] = {g: Margin() for g in self.harness.guards}
        self.out = Checked(CpsResult(
            nodeid=request.nodeid, formula=request.formula, name=request.name,
            system=request.system.name, slice=SliceInfo.from_slice(self.harness.slice),
            seed=request.seed, test_seed=request.test_seed, backend=self.harness.backend,
            profile=request.profile, budget=request.campaign or request.budget,
            horizon=request.horizon, run_seconds=self.harness.seconds))

    def run(self) -> Checked:
        out, res = self.out, self.out.result
        try:
            cex = self._replay()
            if self.request.campaign:
                # a campaign escalates its own violations; a failing replay it
                # did not outdo is escalated below
                if self._campaign():
                    cex = None
            elif cex is None and res.missed is None:
                cex = self._search()
            if cex is not None and not out.interrupted:
                self.harness.check_repeatable(cex, Fidelity.SURROGATE, violated=True)
            if not out.interrupted:
                self.harness.verify_skipping(cex or self.best_so_far()[0])
            if cex is not None:
                self._escalate(cex, interrupted=out.interrupted)
            elif not res.violated and not out.interrupted:
                self._near_misses()
            # nightly: whatever the verdict, both models on a uniform and an
            # adversarial sample (what teaches the margins where it matters)
            if self.request.conformance > 0 and not out.interrupted and \
                    self.request.skip_full is None and self.harness.slice.reduced:
                self._conform(cex)
        except CpsError as exc:
            self._failed(exc)
        finally:
            if res.surrogate is not None:
                res.surrogate.seconds = self.harness.surrogate_seconds
            res.full_runs = self.harness.full_runs
            self._keep_margin()
        return out

    def best_so_far(self) -> tuple[dict[str, Any] | None, float | None]:
        """The lowest-robustness configuration the search has seen, if any."""
        if self.search is None or self.search.outcome.best_config is None:
            return None, None
        return self.search.outcome.best_config, self.search.outcome.best_robustness

    # -- the stages ---------------------------------------------------------------
    def _replay(self) -> dict[str, Any] | None:
        if self.store is None:
            return None
        loaded = self.store.load(self.request.nodeid, self.request.formula)
        self.out.problems.extend(loaded.problems)
        self.out.notes.extend(loaded.notes)
        self.stored_keys = {e["key"] for e in loaded.entries}
        stored = loaded.margins.get(self.request.formula)
        self.margin = Margin.from_dict(stored, fixed=self.request.margin)
        kept = stored.get("guards") if isinstance(stored, dict) else None
        for g in self.guard_margins:
            self.guard_margins[g] = Margin.from_dict((kept or {}).get(g))
        found = replay(self.harness, loaded.entries, self.request.nodeid,
                       full=self.request.skip_full is None)
        self.out.problems.extend(found.problems)
        self.out.entries.extend(found.updates)
        res = self.out.result
        res.replays = found.replays
        if found.verdict is not None:
            res.surrogate = found.verdict
        if found.missed is not None and found.failing is None:
            row = found.missed
            res.missed, res.counterexample = row, dict(row["config"])
            res.surrogate = Verdict(RunVerdict.SATISFIED, robustness=row["surrogate"],
                                    reason=f"stored missed violation {row['key']} still "
                                           f"fails on the full model")
            res.full = Verdict(FullVerdict.CONFIRMED, robustness=row["full"],
                               seconds=row["seconds"],
                               first_violation_s=row["first_violation_s"])
        return found.failing

    def _search(self) -> dict[str, Any] | None:
        req, res = self.request, self.out.result
        self.search = Search(space=req.system.space, free=self.harness.slice.params,
                             evaluate=self.harness.judge, seed=req.test_seed,
                             max_examples=req.budget, progress=self.progress,
                             shrink=req.shrink, method=req.search,
                             prefetch=self.harness.prefetch)
        if self.search.note:
            self.out.notes.append(f"{req.nodeid}: {self.search.note}")
        found = self.search.falsify()
        res.examples = found.examples
        res.first_violation_run = found.first_violation_run
        res.search_runs, res.shrink_runs = found.search_runs, found.shrink_runs
        res.best_robustness = found.best_robustness if found.examples else None
        if found.crash is not None:
            raise found.crash
        verdict = RunVerdict.SATISFIED if found.counterexample is None else RunVerdict.VIOLATED
        res.surrogate = Verdict(verdict, robustness=found.robustness,
                                first_violation_s=found.first_violation_s,
                                modes=self._modes_of(found.counterexample))
        return found.counterexample

    def _modes_of(self, cex: dict[str, Any] | None) -> dict[str, str]:
        """The modes at the counterexample's first violation, as the search judged it
        (its judgement is kept: no second run for the names)."""
        if cex is None:
            return {}
        assert self.search is not None
        judged = self.search.judgement_of(cex) or self.harness.judge(cex)
        return dict(judged.modes)

    def _escalate(self, cex: dict[str, Any], interrupted: bool = False) -> None:
        res = self.out.result
        if not self.harness.slice.reduced:
            run = self._unreduced(cex)
        else:
            self._provisional(cex)
            run = escalate(self.harness, cex,
                           "interrupted (Ctrl-C)" if interrupted else self.request.skip_full)
        res.counterexample, res.full = dict(cex), run.verdict
        surrogate = res.surrogate.robustness if res.surrogate else None
        if run.trace is not None:
            learn_pair(self.harness, self.margin, self.guard_margins, cex, surrogate, run)
        self.out.entries.append(new_entry(
            self.request.formula, cex, entry_kind(run.verdict.verdict), surrogate=surrogate,
            full=run.verdict.verdict, full_robustness=run.verdict.robustness,
            reason=run.verdict.reason))
        self._evidence(cex, run)
        if run.trace is not None:  # a confirmed bug must be the model's, not an earlier run's
            self.harness.check_repeatable(cex, Fidelity.FULL, first=run.trace)

    def _unreduced(self, cex: dict[str, Any]) -> FullRun:
        """The full verdict of a slice without reduction: the surrogate's own.

        The surrogate ran every component at full fidelity, and the pipeline
        has checked that its run of ``cex`` repeats and that skipping ahead
        reproduced the stepped run, so running the full model again would
        only repeat it: its verdict is final, escalated or not.
        """
        sur = self.out.result.surrogate
        return FullRun(Verdict(
            FullVerdict.CONFIRMED, robustness=sur.robustness if sur else None,
            first_violation_s=sur.first_violation_s if sur else None,
            modes=dict(sur.modes) if sur else {},
            reason="no reduction: the surrogate is the full model (every component at "
                   "full fidelity, no stand-in), so its verdict is final"))

    def _conform(self, cex: dict[str, Any] | None) -> None:
        req, res = self.request, self.out.result
        configs = conformance.sample(self.harness, req.conformance, req.test_seed)
        outcome = self.search.outcome if self.search is not None else None
        violating = [c for c in (cex, outcome.best_config if outcome else None)
                     if c is not None and self.harness.judge(c).violated]
        hard = conformance.adversarial(self.harness, req.conformance,
                                       near=outcome.near if outcome else [],
                                       violating=violating)
        # conform() checks the skipping surrogate on each (escalation.judge_full)
        found = conformance.conform(self.harness, configs, hard, self.margin,
                                    self.guard_margins)
        res.agreement = found.agreement()
        for row in [*found.missed, *found.missed_adversarial]:
            self.out.entries.append(new_entry(
                req.formula, row["config"], EntryKind.MISSED, surrogate=row["surrogate"],
                full=FullVerdict.CONFIRMED, full_robustness=row["full"]))
        violations = found.surrogate_violations
        if violations and not res.violated:
            row = violations[0]
            res.surrogate = Verdict(RunVerdict.VIOLATED, robustness=row["surrogate"],
                                    reason="found by the conformance sample")
            self._escalate(row["config"])

    def _campaign(self) -> bool:
        """The campaign stage; whether it found a violation of its own."""
        req, res, out = self.request, self.out.result, self.out
        found = run_campaign(self.harness, formula=req.formula, runs=req.campaign or 0,
                             seed=req.test_seed, skip_full=req.skip_full,
                             progress=self.progress)
        res.examples, res.distinct = found.examples, found.distinct
        res.search_runs = found.examples
        res.campaign = found.summary(list(req.system.margins))
        out.entries.extend(found.entries)
        out.interrupted = found.interrupted
        root = req.artifacts or req.campaign_root
        if root is not None:
            self._wrote(evidence.campaign(
                self.harness, root, req.nodeid,
                f"{req.label}: {len(found.distinct)}/{len(found.points)} violated",
                found.points))
        if found.crash is not None:
            raise found.crash
        if found.surrogate is None:
            if res.surrogate is None:  # a failing replay keeps its verdict
                res.surrogate = Verdict(RunVerdict.SATISFIED,
                                        robustness=found.best_robustness)
            return False
        res.surrogate, res.counterexample, res.full = \
            found.surrogate, found.counterexample, found.full
        if found.counterexample is not None and found.full is not None:
            self._evidence(found.counterexample, FullRun(found.full, found.full_trace))
        return True

    def _near_misses(self) -> None:
        """A surrogate "satisfied" is a pass only past the margin δ: the near
        misses within it go to the full model (``transference.py``)."""
        req, res = self.request, self.out.result
        if req.skip_full is not None or self.search is None or not self.harness.slice.reduced:
            return  # no full model to ask, no other model to ask, or a failing
            #         replay decided already
        budget = req.near_budget
        found = escalate_near(self.harness, self.search.outcome.near, self.margin, budget,
                              self.guard_margins)
        res.transference = found.summary(self.margin, self.guard_margins, budget)
        if found.missed is not None:
            row = found.missed
            res.missed = row
            res.counterexample = dict(row["config"])
            res.full = Verdict(FullVerdict.CONFIRMED, robustness=row["full"],
                               seconds=row["seconds"],
                               first_violation_s=row["first_violation_s"],
                               reason=f"a near miss within {self.margin.describe()}: the "
                                      f"surrogate satisfies it by {row['surrogate']:.4g}")
            self.out.entries.append(new_entry(
                req.formula, row["config"], EntryKind.MISSED, surrogate=row["surrogate"],
                full=FullVerdict.CONFIRMED, full_robustness=row["full"]))

    def _provisional(self, cex: dict[str, Any]) -> None:
        """Store the counterexample before the full model runs, so that nothing
        the full model does (or a kill of this process) can lose it; the entry
        the check returns replaces it (same key)."""
        if self.store is None or self.request.skip_full is not None:
            return
        if entry_key(self.request.formula, cex) in self.stored_keys:
            return   # a replayed entry: already stored, and as more than provisional
        res = self.out.result
        entry = new_entry(self.request.formula, cex, EntryKind.SURROGATE_ONLY,
                          surrogate=res.surrogate.robustness if res.surrogate else None,
                          reason="provisional: stored before its escalation to the full "
                                 "model, which did not finish")
        try:
            self.store.record(self.request.nodeid, [entry])
        except OSError as exc:   # the entry still travels with the result
            self.out.notes.append(f"store: the provisional entry of {self.request.nodeid} "
                                  f"could not be written ({exc})")

    def _keep_margin(self) -> None:
        """What was learned of δ goes to the store (and so to later runs)."""
        guards = {g: m.to_dict() for g, m in self.guard_margins.items() if m.pairs}
        if self.margin.pairs or guards:
            self.out.margins[self.request.formula] = {**self.margin.to_dict(),
                                                      **({"guards": guards} if guards else {})}

    # -- helpers ------------------------------------------------------------------
    def _evidence(self, cex: dict[str, Any], run: FullRun) -> None:
        req = self.request
        if req.artifacts is None:
            return
        self._wrote(evidence.counterexample(
            self.harness, req.artifacts, req.nodeid, f"{req.nodeid}: {req.formula}",
            req.formula, cex, run.trace))

    def _wrote(self, written: evidence.Written) -> None:
        self.out.result.artifacts.extend(written.files)
        self.out.notes.extend(written.notes)

    def _failed(self, exc: CpsError) -> None:
        """A check that could not be done: the error, and its configuration kept."""
        self.out.result.error = str(exc)
        self.out.error = exc
        config = exc.config
        if config:
            self.out.entries.append(new_entry(self.request.formula, config, EntryKind.CRASH,
                                              reason=str(exc)))


def run_check(request: CheckRequest, store: Store | None,
              progress: Progress | None = None, executor: Executor | None = None) -> Checked:
    """Check ``request``: replay (when ``store`` is given), search or campaign,
    escalate, conform. A user's fault comes back as ``Checked.error``; on
    Ctrl-C the best configuration seen is recorded in ``store`` at once (no
    counterexample is ever lost), then the interrupt goes on."""
    pipeline = Pipeline(request, store, progress, executor)
    try:
        return pipeline.run()
    except KeyboardInterrupt:
        config, rho = pipeline.best_so_far()
        if config is not None and store is not None:
            store.record(request.nodeid, [new_entry(request.formula, config,
                                                    EntryKind.INTERRUPTED, surrogate=rho)])
        raise
