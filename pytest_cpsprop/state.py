"""Per-run state, and what the hooks do before the first stl test.

pytest loads the plugin in every session, most of which have no stl test, so
this module is light: the state of a run lives in ``config.stash`` (see
:class:`RunState`, never module globals, so several pytest runs in one
process (pytester) and xdist workers stay apart), and the few things every
session does with it are here. The pipeline, and ``session.py`` that joins
it to the hooks, are imported by ``plugin.py`` once a test marked ``stl`` is
collected or its result arrives (``layers.DEFERRED_BY_PLUGIN``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from . import __version__
from .options import Settings

if TYPE_CHECKING:  # pragma: no cover
    from .executor import Executor
    from .results import CpsResult
    from .store import Store


@dataclass
class RunState:
    settings: Settings
    is_worker: bool
    results: list[CpsResult] = field(default_factory=list)   # controller side
    outcomes: dict[str, str] = field(default_factory=dict)
    notes: set[str] = field(default_factory=set)
    store_paths: dict[str, str] = field(default_factory=dict)
    #: where full-model runs go (None: in-process, --cps-full-inprocess, or
    #: not needed yet)
    executor: Executor | None = None
    #: the directory for parses of store files kept across sessions, in
    #: pytest's cache directory (None without one: ``-p no:cacheprovider``)
    cache_dir: Callable[[], Path] | None = None
    #: the store, one for the session, so each file is parsed once; made by
    #: ``session.store_of`` when a result first needs it (and never under
    #: --cps-store=none)
    store: Store | None = None
    #: why the JSON report could not be written at the end, if it could not
    report_error: str | None = None

    @property
    def writes_report(self) -> bool:
        """Whether this process writes the JSON report (``--cps-report``, the
        controller only): also when no stl test ran, as an empty report."""
        return not self.is_worker and self.settings.report is not None

    def close(self) -> None:
        """Stop the full-model workers, if any were started."""
        if self.executor is not None:
            self.executor.close()
            self.executor = None


def cache_dir(config: pytest.Config) -> Callable[[], Path] | None:
    """Where kept parses of store files go: pytest's cache directory, if the
    session has one (the directory is made when a store file is first read)."""
    cache = getattr(config, "cache", None)
    if cache is None:
        return None
    return lambda: cache.mkdir("cpsprop-store")


def header(state: RunState) -> str:
    s = state.settings
    store = "" if s.store is not None else \
        ", store none (no replay, nothing stored: --cps-store=none)"
    return (f"cpsprop: pytest-cpsprop {__version__}, seed {s.seed}, profile {s.profile}, "
            f"stl backend {s.stl_backend}{store}")


def record_outcome(state: RunState, rep: pytest.TestReport) -> None:
    """Remember how each test ended, for the JSON report of its stl result."""
    if rep.when == "call" or (rep.when == "setup" and rep.outcome != "passed"):
        outcome: str = "xfailed" if hasattr(rep, "wasxfail") and rep.skipped else \
            rep.outcome
        if rep.when == "setup" and rep.failed:
            outcome = "error"
        state.outcomes[rep.nodeid] = outcome


def report_failure(state: RunState) -> None:
    """Say, last of all, that the JSON report could not be written."""
    if state.report_error is None:
        return
    sys.stdout.flush()   # the failures and the summary come first
    print(f"ERROR: {state.report_error}", file=sys.stderr, flush=True)
