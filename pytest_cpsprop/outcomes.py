"""Every word the plugin uses for an outcome, defined once.

A check speaks of outcomes at four levels: what each fidelity said of one
configuration (a *verdict*), what a stored counterexample is and what its
replay said (an *entry kind*, an *entry status*, a *replay status*), and
what the whole test stands for (a *kind*: passed, confirmed, mismatch, ...).
They are string-valued enums, so the JSON report, the stored YAML and the
JUnit properties keep the plain strings they always had, and a value read
back from any of them compares equal to its member.

The tables at the end are the only place where one level is mapped to
another: adding an outcome means adding a member and a row here.
"""

from __future__ import annotations

from enum import Enum


class Name(str, Enum):
    """A string-valued enum that prints, formats and hashes as its value.

    Hashing as the string makes a member and the plain string read back from
    a report interchangeable as dictionary keys.
    """

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)

    def __hash__(self) -> int:
        return hash(self.value)


class Fidelity(Name):
    """Which model a run used: the property slice, or every component."""

    SURROGATE = "surrogate"
    FULL = "full"


class RunVerdict(Name):
    """What the property says of one run, at either fidelity.

    The surrogate's verdict of a test is one of these; a full run's, before it
    is compared with the surrogate, too.
    """

    SATISFIED = "satisfied"
    VIOLATED = "violated"


class FullVerdict(Name):
    """What the full model says of a configuration.

    ``SATISFIED`` is a full run that holds, before it is compared with a
    surrogate counterexample; compared, it becomes ``NOT_REPRODUCED``.
    """

    CONFIRMED = "confirmed"
    NOT_REPRODUCED = "not_reproduced"
    SATISFIED = "satisfied"
    SKIPPED = "skipped"
    ERROR = "error"
    TIMEOUT = "timeout"


#: full verdicts that judged nothing: the run did not happen or did not finish
UNJUDGED = frozenset({FullVerdict.SKIPPED, FullVerdict.ERROR, FullVerdict.TIMEOUT})


class Kind(Name):
    """What one stl test stands for: ``passed``, or how it failed."""

    PASSED = "passed"
    ERROR = "error"
    CONFIRMED = "confirmed"
    MISMATCH = "mismatch"
    MISSED_VIOLATION = "missed_violation"
    FULL_ERROR = "full_error"
    SURROGATE_ONLY = "surrogate_only"
    UNDECIDED = "undecided"    # satisfied, but near misses within δ went unchecked


class EntryKind(Name):
    """How a stored counterexample failed."""

    CONFIRMED = "confirmed"            # violated on the surrogate and on the full model
    MISMATCH = "mismatch"              # violated on the surrogate, not on the full model
    SURROGATE_ONLY = "surrogate_only"  # violated on the surrogate, full model not run
    MISSED = "missed"                  # the full model violated where the surrogate did not
    CRASH = "crash"                    # the simulation raised
    INTERRUPTED = "interrupted"        # the best configuration of an interrupted search
    FULL_FAULT = "full_fault"          # the full model crashed or timed out on it


class EntryStatus(Name):
    """What a stored counterexample's last replay said, as the store keeps it."""

    FAILING = "failing"
    FIXED = "fixed"


class ReplayStatus(Name):
    """What replaying a stored counterexample said in this run."""

    STILL_FAILING = "still_failing"
    FIXED = "fixed"
    REGRESSED = "regressed"    # fixed before, failing again
    UNFIT = "unfit"            # no longer fits the configuration space


# -- the tables ---------------------------------------------------------------

#: a surrogate violation, by the full model's verdict on it: the kind of the
#: test and the kind of its store entry
_BY_FULL: dict[FullVerdict, tuple[Kind, EntryKind]] = {
    FullVerdict.CONFIRMED: (Kind.CONFIRMED, EntryKind.CONFIRMED),
    FullVerdict.NOT_REPRODUCED: (Kind.MISMATCH, EntryKind.MISMATCH),
    FullVerdict.SKIPPED: (Kind.SURROGATE_ONLY, EntryKind.SURROGATE_ONLY),
    FullVerdict.ERROR: (Kind.FULL_ERROR, EntryKind.FULL_FAULT),
    FullVerdict.TIMEOUT: (Kind.FULL_ERROR, EntryKind.FULL_FAULT),
}

#: the first line of a failing test's message
HEADLINES: dict[Kind, str] = {
    Kind.CONFIRMED: "property violated: the surrogate counterexample is confirmed on the "
                    "full model",
    Kind.MISMATCH: "surrogate mismatch: the surrogate violates the property but the full "
                   "model does not reproduce it",
    Kind.SURROGATE_ONLY: "property violated on the surrogate (full model not run)",
    Kind.FULL_ERROR: "property violated on the surrogate; the full-model run failed",
    Kind.MISSED_VIOLATION: "missed violation: the full model violates the property where "
                           "the surrogate is satisfied",
    Kind.UNDECIDED: "undecided: the surrogate satisfies the property, but not by more than "
                    "its error on some configurations, and the full model was not asked "
                    "about all of them",
}


def kind_of_violation(full: str | None) -> Kind:
    """The kind of a test whose surrogate violated, given the full verdict."""
    verdict = FullVerdict(full) if full is not None else FullVerdict.SKIPPED
    return _BY_FULL.get(verdict, (Kind.SURROGATE_ONLY, EntryKind.SURROGATE_ONLY))[0]


def entry_kind(full: str) -> EntryKind:
    """The store entry kind of a surrogate counterexample, given the full verdict."""
    return _BY_FULL.get(FullVerdict(full), (Kind.FULL_ERROR, EntryKind.FULL_FAULT))[1]


def entry_status(replay: str) -> EntryStatus:
    """What the store keeps of a replay: fixed, or failing."""
    return EntryStatus.FIXED if replay == ReplayStatus.FIXED else EntryStatus.FAILING
