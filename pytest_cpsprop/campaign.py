"""Campaign mode: measure the failure region instead of stopping at the first bug.

``--cps-campaign=N`` runs N surrogate examples per test past the first
violation, keeps every run as a point (robustness, the system's margins),
collects the distinct violations, and escalates every one of them to the
full model, so that a crashing or hanging full model loses none of them. The
test's counterexample is the worst confirmed violation (or the worst of all,
when none is confirmed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .component import Trace
from .errors import CpsError
from .escalation import escalate_many
from .harness import Harness
from .oracle import Judgement
from .outcomes import FullVerdict, RunVerdict, entry_kind
from .results import Verdict
from .search import Search
from .store import new_entry


@dataclass
class Campaigned:
    """What a campaign found."""

    examples: int = 0
    points: list[dict[str, Any]] = field(default_factory=list)
    distinct: list[dict[str, Any]] = field(default_factory=list)
    entries: list[dict[str, Any]] = field(default_factory=list)
    surrogate: Verdict | None = None         # None: no violation
    counterexample: dict[str, Any] | None = None
    full: Verdict | None = None
    full_trace: Trace | None = None
    interrupted: bool = False
    crash: CpsError | None = None
    best_robustness: float | None = None

    def summary(self, margins: list[str]) -> dict[str, Any]:
        n = self.examples
        # the test's row shows one counterexample's full verdict; this counts
        # every distinct violation the full model confirmed
        confirmed = sum(d.get("full") == FullVerdict.CONFIRMED for d in self.distinct)
        return {"runs": n, "violations": len(self.distinct), "confirmed": confirmed,
                "rate": len(self.distinct) / n if n else 0.0,
                "interrupted": self.interrupted, "margins": margins}


def run_campaign(harness: Harness, *, formula: str, runs: int, seed: int,
                 skip_full: str | None, progress: Callable[[int, float], None] | None
                 ) -> Campaigned:
    """Search ``runs`` examples, then escalate every distinct violation."""
    out = Campaigned()
    margins = harness.system.margins

    def evaluate(config: dict[str, Any]) -> Judgement:
        trace, judgement = harness.run_judged(config, everything=bool(margins))
        point = {"config": dict(config), "robustness": judgement.robustness,
                 "violated": judgement.violated}
        for name, fn in margins.items():
            point[name] = float(fn(config, trace))
        out.points.append(point)
        return judgement

    search = Search(space=harness.system.space, free=harness.slice.params,
                    evaluate=evaluate, seed=seed, max_examples=runs, progress=progress)
    found = search.campaign(runs)
    out.examples, out.interrupted, out.crash = found.examples, found.interrupted, found.crash
    out.best_robustness = found.best_robustness if found.examples else None
    out.distinct = [{"config": c, "robustness": r} for c, r in found.violations]
    if found.crash is not None or not found.violations:
        return out
    skip = "interrupted (Ctrl-C)" if found.interrupted else skip_full
    judged = []
    ordered = sorted(found.violations, key=lambda v: v[1])
    # independent runs: one batch to the executor, folded in this order
    full_runs = escalate_many(harness, [config for config, _ in ordered], skip)
    for (config, rho), run in zip(ordered, full_runs, strict=True):
        full = run.verdict
        out.entries.append(new_entry(formula, config, entry_kind(full.verdict),
                                     surrogate=rho, full=full.verdict,
                                     full_robustness=full.robustness, reason=full.reason))
        judged.append((config, rho, run))
    out.distinct = [{"config": c, "robustness": r, "full": run.verdict.verdict,
                     "reason": run.verdict.reason} for c, r, run in judged]
    confirmed = [j for j in judged if j[2].verdict.verdict == FullVerdict.CONFIRMED]
    config, rho, run = (confirmed or judged)[0]
    out.surrogate = Verdict(RunVerdict.VIOLATED, robustness=rho,
                            reason=f"worst of {len(judged)} distinct violations")
    out.counterexample, out.full, out.full_trace = dict(config), run.verdict, run.trace
    return out
