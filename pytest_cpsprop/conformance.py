"""Conformance: does the surrogate agree with the full model where it says "satisfied"?

Under ``--cps-full``, a test whose search found no violation runs a sample of
configurations of the whole space (not only the slice's parameters: the
point is to check that what the slice dropped really does not matter) on
both fidelities. A *miss* is a configuration the full model violates but the
surrogate satisfies: the surrogate would hide a real bug there, and the test
fails as a missed violation. Configurations the full model could not judge
(error, timeout, skipped) are kept as faults, outside the agreement count.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

from .escalation import judge_full
from .harness import Harness
from .outcomes import UNJUDGED, FullVerdict


@dataclass
class Conformance:
    """Both fidelities' verdicts on a sample, and how often they agree."""

    judged: list[dict[str, Any]] = field(default_factory=list)
    faults: list[dict[str, Any]] = field(default_factory=list)

    @property
    def agree(self) -> int:
        return sum(r["agree"] for r in self.judged)

    @property
    def missed(self) -> list[dict[str, Any]]:
        return [r for r in self.judged if r["missed"]]

    @property
    def surrogate_violations(self) -> list[dict[str, Any]]:
        """Sampled configurations the surrogate itself violates: violations
        the search missed, counterexamples like any other."""
        return [r for r in self.judged if r["surrogate"] < 0]

    def agreement(self) -> dict[str, Any]:
        """The summary a CpsResult keeps."""
        n = len(self.judged)
        return {"configs": n, "agree": self.agree,
                "rate": (self.agree / n) if n else None,
                "missed": self.missed, "faults": self.faults}


def sample(harness: Harness, n: int, seed: int) -> list[dict[str, Any]]:
    """``n`` configurations of the whole space: half boundary-biased, half uniform."""
    rng = random.Random(seed ^ 0x5EED)
    space = harness.system.space
    half = n // 2
    return [space.sample(rng, boundary=0.5) for _ in range(half)] + \
           [space.sample(rng) for _ in range(n - half)]


def conform(harness: Harness, configs: list[dict[str, Any]]) -> Conformance:
    """Judge each configuration on both fidelities."""
    out = Conformance()
    for config in configs:
        s = harness.judge(config)
        f = judge_full(harness, config).verdict
        if f.verdict in UNJUDGED:
            out.faults.append({"config": dict(config), "surrogate": s.robustness,
                               "full": f.verdict, "reason": f.reason})
            continue
        full_violates = f.verdict == FullVerdict.CONFIRMED
        out.judged.append({"config": dict(config), "surrogate": s.robustness,
                           "full": f.robustness, "agree": s.violated == full_violates,
                           "missed": full_violates and not s.violated})
    return out
