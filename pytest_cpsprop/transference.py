"""Transference: a surrogate "satisfied" counts only past the surrogate's own error.

The surrogate is a reduced model: its robustness differs from the full
model's by some error. A configuration it satisfies by less than that error
may well be violated by the full model; on the example drone, every missed
violation measured had a surrogate robustness below about 5e-4. So a
surrogate verdict is trusted only where its margin exceeds δ, the
*transference margin* of the property:

    δ = SAFETY x max |rho_surrogate - rho_full|

over every configuration judged on both models so far (escalated
counterexamples, near misses, conformance samples). Configurations the
search saw with 0 <= rho < δ are escalated to the full model, lowest rho first,
within a per-test budget; each escalation also teaches δ. A full violation
among them is a missed violation; near misses left unescalated when the
budget runs out leave the test *undecided*: the tool says it could not tell
rather than call it satisfied.

Before any pair is known, δ is infinite: nothing is known of the error, so
every satisfying configuration is a near miss and the lowest ones are
escalated first; those runs give the first δ. It is persisted in the store
so that later runs start from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from .escalation import judge_full
from .harness import Harness
from .outcomes import UNJUDGED, FullVerdict

#: δ is this multiple of the largest error seen: a maximum over a sample
#: underestimates the maximum over the space, and the near misses are where
#: the error is least known; 2 is a judgement, stated, not a fitted number
SAFETY = 2.0


@dataclass
class Margin:
    """What is known of the surrogate's error on one property."""

    pairs: int = 0              # configurations judged on both models
    max_error: float = 0.0      # the largest |rho_surrogate - rho_full| among them
    fixed: float | None = None  # a δ the user set (marker margin=, --cps-margin)

    @property
    def delta(self) -> float:
        if self.fixed is not None:
            return self.fixed
        return SAFETY * self.max_error if self.pairs else math.inf

    def learn(self, surrogate: float | None, full: float | None) -> None:
        """One configuration judged on both models."""
        if surrogate is None or full is None or not (math.isfinite(surrogate)
                                                      and math.isfinite(full)):
            return
        self.pairs += 1
        self.max_error = max(self.max_error, abs(surrogate - full))

    def describe(self) -> str:
        if self.fixed is not None:
            return f"margin δ={self.fixed:.3g} (set)"
        if not self.pairs:
            return "margin δ unknown (no full run yet)"
        return (f"margin δ={self.delta:.3g} ({SAFETY:g} times the largest error "
                f"{self.max_error:.3g} over {self.pairs} pairs)")

    def to_dict(self) -> dict[str, Any]:
        """What the store keeps (``fixed`` is the user's, never stored)."""
        return {"pairs": self.pairs, "max_error": self.max_error}

    @classmethod
    def from_dict(cls, data: Any, fixed: float | None = None) -> Margin:
        """A stored margin; anything unreadable starts afresh."""
        try:
            pairs, error = int(data["pairs"]), float(data["max_error"])
        except (TypeError, KeyError, ValueError):
            return cls(fixed=fixed)
        if pairs < 0 or not math.isfinite(error) or error < 0:
            return cls(fixed=fixed)
        return cls(pairs=pairs, max_error=error, fixed=fixed)


@dataclass
class NearMisses:
    """What escalating the near misses found."""

    escalated: list[dict[str, Any]] = field(default_factory=list)
    missed: dict[str, Any] | None = None   # a near miss the full model violates
    undecided: int = 0                     # near misses within δ left unjudged
    faults: list[dict[str, Any]] = field(default_factory=list)

    def summary(self, margin: Margin, budget: int) -> dict[str, Any]:
        """The record a CpsResult keeps (``transference``)."""
        return {"delta": None if math.isinf(margin.delta) else margin.delta,
                "pairs": margin.pairs, "max_error": margin.max_error,
                "fixed": margin.fixed is not None, "budget": budget,
                "escalated": len(self.escalated), "undecided": self.undecided,
                "missed": self.missed is not None, "line": margin.describe()}


def escalate_near(harness: Harness, near: list[tuple[float, dict[str, Any]]],
                  margin: Margin, budget: int) -> NearMisses:
    """Escalate the near misses within δ, lowest robustness first, at most
    ``budget`` of them; stop at the first the full model violates."""
    out = NearMisses()
    pending = sorted(near, key=lambda n: n[0])
    while pending and pending[0][0] < margin.delta and len(out.escalated) + \
            len(out.faults) < budget:
        rho, config = pending.pop(0)
        full = judge_full(harness, config).verdict
        row = {"config": dict(config), "surrogate": rho, "full": full.robustness,
               "verdict": full.verdict}
        if full.verdict in UNJUDGED:
            out.faults.append({**row, "reason": full.reason})
            continue
        margin.learn(rho, full.robustness)
        out.escalated.append(row)
        if full.verdict == FullVerdict.CONFIRMED:
            out.missed = row
            return out
    out.undecided = len(out.faults) + sum(1 for rho, _ in pending if rho < margin.delta)
    return out
