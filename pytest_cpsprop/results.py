"""Plain result records: what one stl test found, as data.

These dataclasses are the only thing that crosses process boundaries (xdist
workers to the controller) and the only thing the JSON report, the store and
the terminal summary are made of, so they hold plain values and round-trip
through ``to_dict`` / ``from_dict``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

from .outcomes import Kind, RunVerdict, kind_of_violation

if TYPE_CHECKING:  # pragma: no cover
    from .slicing import Slice


def plain(value: Any) -> Any:
    """``value`` made of plain Python values (records become dicts, numpy
    scalars numbers, outcome enums their strings), so YAML and JSON writers
    and xdist's serializer all accept it.

    One pass, building new containers as it goes: ``dataclasses.asdict``
    would deep-copy every value first, which a result with 10,000 replays
    pays for in seconds."""
    if isinstance(value, Enum):
        return value.value
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    return value


@dataclass
class SliceInfo:
    kept: list[str]
    dropped: list[str]
    signals: list[str]
    stand_ins: dict[str, str]
    state_dims: dict[str, int]
    line: str
    #: per mode machine: the modes and transitions kept (Q_phi) and dropped
    modes: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def from_slice(cls, sl: Slice) -> SliceInfo:
        return cls(kept=list(sl.kept), dropped=list(sl.dropped),
                   signals=list(sl.property_signals), stand_ins=dict(sl.stand_ins),
                   state_dims=dict(sl.state_dims), line=sl.line(),
                   modes=[{"machine": m.machine, "kept": list(m.kept),
                           "dropped": list(m.dropped), "transitions": list(m.transitions),
                           "dropped_transitions": list(m.dropped_transitions)}
                          for m in sl.modes])


@dataclass
class Verdict:
    """One fidelity's judgement of one configuration."""

    verdict: str
    robustness: float | None = None
    seconds: float = 0.0
    reason: str = ""
    first_violation_s: float | None = None
    #: per mode machine, the name of its mode at the first violation
    modes: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = plain(self)
        return out


@dataclass
class Replay:
    """A stored counterexample replayed at the start of a run."""

    key: str
    config: dict[str, Any]
    status: str
    robustness: float | None
    previous: str


@dataclass
class CpsResult:
    """Everything the plugin learned for one stl test.

    The ``cps_result`` fixture hands this object to the test body, so users can
    add assertions (``assert cps_result.examples >= 100``).
    """

    nodeid: str
    formula: str                     # the property's STL text, as the marker gives it
    name: str | None = None
    system: str = ""
    slice: SliceInfo | None = None
    examples: int = 0
    budget: int = 0                  # examples the search was allowed
    surrogate: Verdict | None = None
    full: Verdict | None = None
    counterexample: dict[str, Any] | None = None
    agreement: dict[str, Any] | None = None
    replays: list[Replay] = field(default_factory=list)
    seed: int | None = None          # the run's --cps-seed
    test_seed: int | None = None     # the search seed derived from it for this test
    backend: str = ""
    profile: str = "default"
    artifacts: list[str] = field(default_factory=list)
    error: str = ""
    distinct: list[dict[str, Any]] = field(default_factory=list)
    best_robustness: float | None = None
    campaign: dict[str, Any] | None = None
    #: the surrogate's transference margin and what escalating near misses found
    transference: dict[str, Any] | None = None
    #: a configuration the full model violates where the surrogate is satisfied
    missed: dict[str, Any] | None = None
    #: 1-based index of the search's first surrogate run that violated, or None
    first_violation_run: int | None = None
    #: surrogate runs of the search up to its first violation (all, without one)
    search_runs: int = 0
    #: surrogate runs after the first violation (shrinking, simplifying)
    shrink_runs: int = 0
    #: full-model runs of this check, for every purpose (escalation, its
    #: repeatability check, near misses, conformance)
    full_runs: int = 0
    #: how a horizon past the mission was judged ("extend" or "truncate"), and
    #: the simulated seconds of every run of the check
    horizon: str = "extend"
    run_seconds: float | None = None

    @property
    def violated(self) -> bool:
        return self.surrogate is not None and self.surrogate.verdict == RunVerdict.VIOLATED

    @property
    def outcome(self) -> Kind:
        """The kind this result stands for: ``passed``, or how it failed."""
        if self.error:
            return Kind.ERROR
        if self.missed or (self.agreement and self.agreement.get("missed")):
            return Kind.MISSED_VIOLATION
        if not self.violated:
            undecided = self.transference and self.transference.get("undecided")
            return Kind.UNDECIDED if undecided else Kind.PASSED
        return kind_of_violation(self.full.verdict if self.full else None)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = plain(self)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CpsResult:
        data = dict(data)
        if "property" in data:  # the field's name in reports and earlier releases
            data.setdefault("formula", data.pop("property"))
        known = {f.name for f in fields(cls)}
        data = {k: v for k, v in data.items() if k in known}
        if data.get("slice") is not None:
            data["slice"] = SliceInfo(**data["slice"])
        for key in ("surrogate", "full"):
            if data.get(key) is not None:
                data[key] = Verdict(**data[key])
        data["replays"] = [Replay(**r) for r in data.get("replays", [])]
        return cls(**data)
