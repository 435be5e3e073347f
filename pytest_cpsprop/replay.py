"""Replay: every stored counterexample of a test, run again on the surrogate.

This is what makes the store a regression suite: a controller patch meets
every bug found before, before any new search. A replay that still fails is
the test's counterexample (no search needed); one that passes is marked
``fixed`` and keeps being replayed, so that a later failure shows as
``regressed``. A stored configuration that no longer fits the space is
reported, never silently dropped.

A stored *missed violation* (the full model violated it where the surrogate
was satisfied) is replayed on the full model: the surrogate never saw it, so
the surrogate passing it says nothing about whether it is fixed.

A store can hold thousands of entries, and every one is replayed on every
run. Where the worker processes have cores to run on (two or more
``--cps-workers``, or the default one with a second core free for it) the
surrogate runs of a large store are made ahead on them, many to a round
trip (``Harness.prefetch_all``); each entry is still judged here, in store
order, so the replays and their verdicts are those of a serial replay.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from .errors import SpaceError
from .harness import BATCH_PROBE, Harness
from .outcomes import EntryKind, EntryStatus, Fidelity, ReplayStatus, RunVerdict, entry_status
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
    missed: dict[str, Any] | None = None    # a stored missed violation the full model still
    #                                         violates: config, surrogate and full robustness


def replay(harness: Harness, entries: list[dict[str, Any]], nodeid: str,
           full: bool = True) -> Replayed:
    """Replay ``entries`` (store entries of the test ``nodeid``) in order;
    ``full=False`` (no escalation) replays missed violations on the surrogate."""
    out = Replayed()
    plan = [(entry, _adapted(harness, entry), full and entry.get("kind") == EntryKind.MISSED)
            for entry in entries]
    # the surrogate runs to come, in order: the first few are made here (they
    # tell the harness what a run costs), the rest ahead where that pays
    queue = [c for _, c, on_full in plan if not on_full and not isinstance(c, SpaceError)]
    asked = fetched = 0
    for entry, config, on_full in plan:
        previous = entry.get("status", EntryStatus.FAILING)
        if isinstance(config, SpaceError):
            out.replays.append(Replay(entry["key"], entry["config"], ReplayStatus.UNFIT,
                                      None, previous))
            out.problems.append(f"store entry {entry['key']} of {nodeid} no longer fits "
                                f"the space: {config}")
            continue
        if not on_full:
            if asked >= max(fetched, BATCH_PROBE):   # made here so far, nothing ahead
                taken = harness.prefetch_all(queue[asked:])
                fetched = asked + taken if taken else len(queue)
            asked += 1
        started = time.perf_counter()
        judgement = harness.judge(config, Fidelity.FULL if on_full else Fidelity.SURROGATE)
        seconds = time.perf_counter() - started
        status = _status(judgement.violated, previous)
        out.replays.append(Replay(entry["key"], config, status, judgement.robustness,
                                  previous))
        if entry_status(status) != previous:  # rewrite a committed store only when news
            out.updates.append({"key": entry["key"], "property": entry["property"],
                                "config": entry["config"], "status": entry_status(status).value,
                                "status_changed": now(),
                                "replay_robustness": judgement.robustness})
        if on_full:
            if judgement.violated and out.missed is None:
                out.missed = {"config": config, "full": judgement.robustness,
                              "surrogate": harness.judge(config).robustness,
                              "key": entry["key"], "seconds": seconds,
                              "first_violation_s": judgement.first_violation_s}
            continue
        if judgement.violated and out.failing is None:
            out.failing = config
            out.verdict = Verdict(RunVerdict.VIOLATED, robustness=judgement.robustness,
                                  first_violation_s=judgement.first_violation_s,
                                  modes=judgement.modes,
                                  reason=f"stored counterexample {entry['key']} still fails")
    return out


def _adapted(harness: Harness, entry: dict[str, Any]) -> dict[str, Any] | SpaceError:
    """The entry's configuration fitted to the space, or why it no longer fits."""
    try:
        return harness.system.space.adapt(entry["config"])
    except SpaceError as exc:
        return exc


def _status(violated: bool, previous: str) -> ReplayStatus:
    if not violated:
        return ReplayStatus.FIXED
    return ReplayStatus.REGRESSED if previous == EntryStatus.FIXED else \
        ReplayStatus.STILL_FAILING
