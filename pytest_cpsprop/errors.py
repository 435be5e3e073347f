"""Exceptions the plugin raises on purpose.

Every error a user can cause (a bad property, a bad system description, a bad
configuration space, a faulty simulator) is one of these, so the plugin can
turn it into a message that names the test and the cause instead of a
traceback from deep inside rtamt, Hypothesis or pybullet.
"""

from __future__ import annotations

from typing import Any


class CpsError(Exception):
    """Base class: a problem the user can fix, with a message that says how."""

    #: the configuration the problem happened on, when there is one: the
    #: plugin keeps it in the store as a crash entry
    config: dict[str, Any] | None = None


def missing_module(exc: BaseException) -> str | None:
    """The name of a module whose absence caused ``exc``, if that is the cause."""
    seen = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        seen.add(id(cause))
        if isinstance(cause, ModuleNotFoundError):
            return cause.name
        cause = cause.__cause__ or cause.__context__
    return None


#: what to do about a run that depends on something else than its configuration
RUN_STATE_ADVICE = ("a run must depend only on its configuration: seed every random source "
                    "from it, and keep run state in reset(), not in class attributes, "
                    "globals or files")


class PropertyError(CpsError):
    """The STL property cannot be parsed or reads something nobody provides."""


class TraceError(CpsError):
    """A trace cannot be judged: a signal is missing or holds NaN or inf."""


class SystemDefinitionError(CpsError):
    """The System description is inconsistent (unknown signal, algebraic loop, ...)."""


class SpaceError(CpsError):
    """The configuration space is empty, contradictory or malformed."""


class ReductionError(CpsError):
    """A model reduction is impossible as asked (for example a singular block)."""


class SimulationError(CpsError):
    """A component raised, or produced a non-finite value, during a simulation.

    Carries what a person needs to reproduce it: the component, the simulated
    time and the configuration.
    """

    def __init__(self, message: str, *, component: str | None = None,
                 time: float | None = None, config: dict | None = None) -> None:
        super().__init__(message)
        self.component = component
        self.time = time
        self.config = dict(config) if config is not None else None


class SimulationTimeout(SimulationError):
    """A simulation ran past its wall-clock budget."""
