"""The glue between pytest's hooks and the pipeline.

``plugin.py`` holds hooks only; a hook that has an stl test (or its result)
in hand calls one function here. This module imports the pipeline, so
``plugin.py`` imports it inside those hooks, the first time one of them runs
(``layers.DEFERRED_BY_PLUGIN``): a session without stl tests never loads it.
The state of the run is a :class:`~pytest_cpsprop.state.RunState` in
``config.stash``. Heavy packages (numpy, Hypothesis, rtamt, the simulators)
are imported further down, inside the functions that use them.
"""

from __future__ import annotations

import functools
import pkgutil
import sys
import warnings
from importlib import import_module
from typing import Any

import pytest

import pytest_cpsprop.report as report

from .api import Checked, CheckRequest, run_check
from .errors import CpsError
from .executor import ClusterUnreachable, Executor, make_executor
from .failures import FAILURES, CheckError, CpspropWarning, PropertyViolation
from .marker import StlSpec, parse_marker
from .options import Settings
from .outcomes import FullVerdict
from .parsecache import ParseCache
from .results import CpsResult
from .state import RunState
from .stl import as_property
from .store import Store
from .system import System

__all__ = ["CpspropWarning", "RunState"]



def store_of(state: RunState) -> Store | None:
    """The session's store, made when a result first needs it (None under
    --cps-store=none)."""
    s = state.settings
    if state.store is None and s.store is not None:
        parses = ParseCache(state.cache_dir) if state.cache_dir is not None else None
        state.store = Store(s.store, s.lock_timeout, parses)
    return state.store


def spec_for(item: pytest.Item) -> StlSpec | None:
    """The checked stl marker of ``item``; raises CpsError if it is malformed."""
    marks = list(item.iter_markers("stl"))
    if not marks:
        return None
    if len(marks) > 1:
        raise CpsError(f"{item.nodeid}: one stl marker per test (found {len(marks)}); "
                       f"write one test per property, or combine them with 'and'")
    spec = parse_marker(marks[0])
    as_property(spec.property)  # a syntax error fails collection, not the run
    return spec


def get_system(request: pytest.FixtureRequest, spec: StlSpec) -> System:
    try:
        value = request.getfixturevalue(spec.system)
    except pytest.FixtureLookupError:
        raise CheckError(
            f"stl marker: system={spec.system!r} names no fixture visible to "
            f"{request.node.nodeid}; define a fixture that returns a "
            f"pytest_cpsprop.System") from None
    except CpsError as exc:  # a bad System or Space description, raised while building
        raise CheckError(f"fixture {spec.system!r} could not build its System: "
                         f"{type(exc).__name__}: {exc}") from None
    if not isinstance(value, System):
        raise CheckError(
            f"stl marker: fixture {spec.system!r} returned {type(value).__name__} "
            f"({value!r:.80}), not a pytest_cpsprop.System")
    return value


def request_for(nodeid: str, spec: StlSpec, system: System, s: Settings) -> CheckRequest:
    """What a marked test asks for, with the options' precedence applied."""
    budget = s.pick("max_examples", spec.max_examples) or 100
    near = s.pick("escalate_budget", spec.escalate_budget)
    skip_full = ("--cps-no-escalate" if s.no_escalate else
                 "escalate=False on the marker" if not spec.escalate else None)
    return CheckRequest(
        nodeid=nodeid, formula=spec.property, system=system, name=spec.name,
        budget=budget * s.full_factor if s.full else budget, seed=s.seed,
        profile=s.profile,
        conformance=s.pick("conformance", spec.conformance) if s.full else 0,
        campaign=s.campaign, skip_full=skip_full,
        near_budget=near * s.full_factor if s.full else near,
        margin=s.pick("margin", spec.margin),
        full_timeout=s.pick("full_timeout", spec.full_timeout),
        stl_backend=s.stl_backend, search=s.pick("search", spec.search),
        artifacts=s.artifacts, shrink=spec.shrink and not s.no_shrink,
        horizon=s.pick("horizon", spec.horizon),
        campaign_root=s.store.parent / "artifacts" if s.store is not None else None)


def run_check_for(request: pytest.FixtureRequest, spec: StlSpec, state: RunState) -> Checked:
    """The pipeline for one test, with interrupt safety and clear errors.

    Always returns a Checked (never raises a user's fault): a problem found
    before the search starts (no such fixture, a bad System, a property that
    does not fit it) is a Checked with an error, so it still reaches the JSON
    report and JUnit, like a crash during the search.
    """
    item = request.node
    settings = state.settings
    _load_every_module()
    progress = _progress(request.config, item.nodeid)
    try:
        try:
            system = get_system(request, spec)
            checked = run_check(request_for(item.nodeid, spec, system, settings),
                                store_of(state), progress, _executor(state, progress))
        finally:
            if state.executor is not None:
                state.executor.progress = None
            if progress is not None:
                progress.finish()
    except (CheckError, CpsError) as exc:
        message = str(exc) if isinstance(exc, CheckError) else f"{item.nodeid}: {exc}"
        result = CpsResult(nodeid=item.nodeid, formula=spec.property, name=spec.name,
                           seed=settings.seed, profile=settings.profile, error=message)
        return Checked(result, error=CheckError(message))
    state.notes.update(checked.notes)
    if state.executor is not None:
        state.notes.update(state.executor.notes)
    full = checked.result.full
    if full and full.verdict == FullVerdict.SKIPPED and full.reason.endswith("not installed"):
        state.notes.add(f"full model skipped: {full.reason}; the surrogate "
                        f"still ran (install the 'full' extra)")
    if checked.interrupted:  # a campaign stopped by Ctrl-C: report it, then stop
        request.session.shouldstop = "cpsprop campaign interrupted"
    return checked


def connect(state: RunState) -> None:
    """At start-up, reach the cluster a run names: an address nobody answers
    at is a usage error now (within ``executor.CONNECT_TIMEOUT``), not a
    fault in every test later."""
    if state.settings.cluster is not None and not state.settings.full_inprocess:
        try:
            state.executor = make_executor(state.settings.workers, state.settings.cluster)
        except ClusterUnreachable as exc:
            raise pytest.UsageError(str(exc)) from None


def _executor(state: RunState, progress: _Progress | None) -> Executor | None:
    """The session's executor (``--cps-workers``, ``--cps-cluster``), made on
    first use, showing its batches on this test's progress line."""
    s = state.settings
    if s.full_inprocess:
        return None
    if state.executor is None:
        try:
            state.executor = make_executor(s.workers, s.cluster)
        except ClusterUnreachable as exc:   # an xdist worker that cannot reach it
            raise CheckError(str(exc)) from None
    state.executor.progress = progress.runs if progress is not None else None
    return state.executor


@functools.cache
def _own_modules() -> tuple[str, ...]:
    """Every module of this package, by dotted name (read from its directory once)."""
    package = sys.modules[__package__]
    return tuple(sorted(m.name for m in pkgutil.walk_packages(package.__path__,
                                                              f"{__package__}.")))


def _load_every_module() -> None:
    """Load every module of the package before a search.

    Hypothesis draws a share of its numbers from literals of the "local"
    modules loaded at that moment (an editable install of this plugin counts
    as local). The search switches that pool off (``search.no_local_constants``);
    this is the second line, for a Hypothesis that keeps it elsewhere: the
    plugin loads its light modules, the first stl test the pipeline, and
    loading the rest here too (the heavy ones, ``layers.HEAVY_MODULES``, and
    the helpers the pipeline does not import) means that which modules
    happen to be loaded does not depend on which tests ran before in this
    process, so a seed's search is the same in a serial run and on any xdist
    worker.
    """
    for name in _own_modules():
        import_module(name)


def warn_problems(checked: Any) -> None:
    """Store problems as named warnings; called once the result is safe on the item,
    so a ``filterwarnings = error`` run still reports and stores what was found."""
    for problem in checked.problems:
        warnings.warn(CpspropWarning(problem), stacklevel=2)


def failure_for(result: CpsResult) -> PropertyViolation | None:
    cls = FAILURES.get(result.outcome)
    return cls(report.failure_message(result)) if cls else None


class _Progress:
    """Live progress of a long search on a terminal: examples and best robustness.

    Written on one line that is rewritten in place and erased at the end, so
    the usual progress dots and the final report look as without the plugin.
    """

    every = 10

    def __init__(self, tr: Any, capman: Any, nodeid: str) -> None:
        self.tr, self.capman, self.nodeid = tr, capman, nodeid
        self.shown = False

    def _write(self, text: str) -> None:
        if self.capman is not None:
            with self.capman.global_and_fixture_disabled():
                self.tr.rewrite(text, erase=True)
        else:
            self.tr.rewrite(text, erase=True)

    def __call__(self, examples: int, best: float) -> None:
        if examples % self.every == 0:
            self.shown = True
            self._write(f"cpsprop {self.nodeid}: {examples} examples, best robustness "
                        f"{best:.4g}")

    def runs(self, done: int, running: int, queued: int) -> None:
        """A batch of full-model runs in progress (``executor.py``)."""
        self.shown = True
        self._write(f"cpsprop {self.nodeid}: full-model runs: {done} completed, "
                    f"{running} running, {queued} queued")

    def finish(self) -> None:
        if self.shown:
            self._write("")


def _progress(config: pytest.Config, nodeid: str) -> _Progress | None:
    """Progress only on an interactive terminal, and not under -q or xdist."""
    tr = config.pluginmanager.get_plugin("terminalreporter")
    if tr is None or not getattr(tr, "isatty", False) or config.get_verbosity() < 0 \
            or hasattr(config, "workerinput"):
        return None
    return _Progress(tr, config.pluginmanager.get_plugin("capturemanager"), nodeid)

def record_result(state: RunState, data: dict[str, Any]) -> None:
    """Keep the result an stl test's teardown report carries, and write its
    store entries (on the controller: an xdist worker's arrive here too)."""
    result = CpsResult.from_dict(data["result"])
    state.results.append(result)
    state.notes.update(data.get("notes") or [])   # an xdist worker's, for the summary
    entries = data.get("entries") or []
    margins = data.get("margins") or {}
    store = store_of(state)
    if store is not None and (entries or margins):
        try:
            path, problems = store.record(result.nodeid, entries, margins)
        except OSError as exc:   # a read-only or full disk must not end the session
            state.notes.add(f"store: could not write the entries of {result.nodeid} "
                            f"under {state.settings.store} ({type(exc).__name__}: {exc}); "
                            f"its counterexample is in the report above")
            return
        state.notes.update(problems)
        if entries:  # a learned margin alone is not news worth a summary line
            state.store_paths[result.nodeid] = str(path)


def terminal_summary(tr: Any, state: RunState) -> None:
    if state.is_worker or not (state.results or state.notes):
        return
    tr.write_sep("=", "cpsprop")
    for row in report.summary_rows(state.results):
        tr.write_line(row)
    if tr.config.get_verbosity() >= 0:
        for block in report.counterexample_blocks(state.results):
            tr.write_line("")
            tr.write_line(block)
    replays = report.replay_lines(state.results)
    if replays:
        tr.write_line("")
        for line in replays:
            tr.write_line(line)
    campaigns = report.campaign_lines(state.results)
    if campaigns:
        tr.write_line("")
        for line in campaigns:
            tr.write_line(line)
    for line in report.store_lines(state.store_paths.values(),
                                   state.store.written if state.store else ()):
        tr.write_line(line)
    for note in sorted(state.notes):
        tr.write_line(f"note: {note}")
