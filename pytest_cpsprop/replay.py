"""Replay: every stored counterexample of a test, run again on the surrogate.

This is what makes the store a regression suite: a controller patch meets
every bug found before, before any new search. A replay that still fails is
the test's counterexample (no search needed); one that passes is marked
``fixed`` and keeps being replayed, so that a later failure shows as
``regressed``. A stored configuration that no longer fits the space is
reported, never silently dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .errors import SpaceError
from .harness import Harness
from .outcomes import EntryStatus, ReplayStatus, RunVerdict, entry_status
from .results import Replay, Verdict
from .store import now


@dataclass
class Replayed:
    """What replaying a test's stored counterexamples found."""

    replays: list[Replay] = field(default_factory=list)
    updates: list[dict[str, Any]] = field(default_factory=list)  # entries whose status changed
    problems: list[str] = field(default_factory=list)
    failing: dict[str, Any] | None = None   # the first stored configuration that still fails
    verdict: Verdict | None = None          # the surrogate's verdict on it


def replay(harness: Harness, entries: list[dict[str, Any]], nodeid: str) -> Replayed:
    """Replay ``entries`` (store entries of the test ``nodeid``) in order."""
    out = Replayed()
    for entry in entries:
        previous = entry.get("status", EntryStatus.FAILING)
        try:
            config = harness.system.space.adapt(entry["config"])
        except SpaceError as exc:
            out.replays.append(Replay(entry["key"], entry["config"], ReplayStatus.UNFIT,
                                      None, previous))
            out.problems.append(f"store entry {entry['key']} of {nodeid} no longer fits "
                                f"the space: {exc}")
            continue
        judgement = harness.judge(config)
        status = _status(judgement.violated, previous)
        out.replays.append(Replay(entry["key"], config, status, judgement.robustness,
                                  previous))
        if entry_status(status) != previous:  # rewrite a committed store only when news
            out.updates.append({"key": entry["key"], "property": entry["property"],
                                "config": entry["config"], "status": entry_status(status).value,
                                "status_changed": now(),
                                "replay_robustness": judgement.robustness})
        if judgement.violated and out.failing is None:
            out.failing = config
            out.verdict = Verdict(RunVerdict.VIOLATED, robustness=judgement.robustness,
                                  first_violation_s=judgement.first_violation_s,
                                  reason=f"stored counterexample {entry['key']} still fails")
    return out


def _status(violated: bool, previous: str) -> ReplayStatus:
    if not violated:
        return ReplayStatus.FIXED
    return ReplayStatus.REGRESSED if previous == EntryStatus.FIXED else \
        ReplayStatus.STILL_FAILING
