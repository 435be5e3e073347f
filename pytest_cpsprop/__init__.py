"""pytest-cpsprop: property-scoped testing of cyber-physical systems.

Mark a test with ``@pytest.mark.stl("<STL property>", system="<fixture>")``;
the plugin slices the system for the property, falsifies the property on a
cheap surrogate with Hypothesis, shrinks the counterexample, and confirms it
on the full model. The same pipeline runs without pytest through
:func:`check`, :func:`judge` and :func:`simulate` (``docs/api.md``).

The public names below are loaded lazily, so that importing the package (as
pytest does when it loads the plugin) stays cheap; a type checker sees them
through the ``TYPE_CHECKING`` imports. The reduction helpers live in
``pytest_cpsprop.reduction`` and the fidelity check in
``pytest_cpsprop.fidelity``.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # pragma: no cover
    from .api import Decision, check, decide, judge, prepare, simulate
    from .component import Component, Trace
    from .errors import (
        CpsError,
        PropertyError,
        ReductionError,
        SimulationError,
        SimulationTimeout,
        SpaceError,
        SystemDefinitionError,
        TraceError,
    )
    from .failures import (
        ConfirmedViolation,
        CpspropWarning,
        FullModelFault,
        MissedViolation,
        PropertyViolation,
        SurrogateMismatch,
        SurrogateOnlyViolation,
        UndecidedVerdict,
    )
    from .harness import Harness, Judged
    from .modes import Mode, ModeMachine, ModeStep, Transition
    from .outcomes import EntryKind, Fidelity, FullVerdict, Kind, ReplayStatus, RunVerdict
    from .pipeline import Checked, CheckRequest, run_check
    from .results import CpsResult, Verdict
    from .schedule import Schedule
    from .skipping import Discrete, Flowing, Forecast
    from .slicing import ModeSlice, Slice
    from .space import Choice, Float, Int, Order, Signal, Space
    from .stl import Property, parse
    from .system import System

_EXPORTS = {
    "check": "api", "decide": "api", "Decision": "api", "judge": "api", "prepare": "api",
    "simulate": "api",
    "CheckRequest": "pipeline", "Checked": "pipeline", "run_check": "pipeline",
    "Component": "component", "Trace": "component", "System": "system",
    "Schedule": "schedule",
    "Flowing": "skipping", "Discrete": "skipping", "Forecast": "skipping",
    "Harness": "harness", "Judged": "harness",
    "Space": "space", "Float": "space", "Int": "space", "Choice": "space",
    "Order": "space", "Signal": "space",
    "Slice": "slicing", "ModeSlice": "slicing",
    "Mode": "modes", "ModeMachine": "modes", "ModeStep": "modes", "Transition": "modes",
    "CpsResult": "results", "Verdict": "results",
    "Kind": "outcomes", "RunVerdict": "outcomes", "FullVerdict": "outcomes",
    "EntryKind": "outcomes", "ReplayStatus": "outcomes", "Fidelity": "outcomes",
    "parse": "stl", "Property": "stl",
    "CpsError": "errors", "PropertyError": "errors", "SystemDefinitionError": "errors",
    "SpaceError": "errors", "SimulationError": "errors", "TraceError": "errors",
    "SimulationTimeout": "errors", "ReductionError": "errors",
    "ConfirmedViolation": "failures", "SurrogateMismatch": "failures",
    "MissedViolation": "failures", "PropertyViolation": "failures",
    "FullModelFault": "failures", "SurrogateOnlyViolation": "failures",
    "UndecidedVerdict": "failures", "CpspropWarning": "failures",
}

__all__ = [
    "CheckRequest", "Checked", "Choice", "Component", "ConfirmedViolation", "CpsError",
    "CpspropWarning", "CpsResult", "Decision", "Discrete", "EntryKind", "Fidelity", "Float",
    "Flowing", "Forecast",
    "FullModelFault", "FullVerdict", "Harness", "Int", "Judged", "Kind", "MissedViolation",
    "Mode", "ModeMachine", "ModeSlice", "ModeStep", "Order", "Property", "PropertyError",
    "PropertyViolation", "ReductionError", "ReplayStatus", "RunVerdict", "Schedule", "Signal",
    "SimulationError", "SimulationTimeout",
    "Slice", "Space", "SpaceError", "SurrogateMismatch", "SurrogateOnlyViolation",
    "System", "SystemDefinitionError", "Trace", "TraceError", "Transition", "UndecidedVerdict",
    "Verdict",
    "__version__",
    "check", "decide", "judge", "parse", "prepare", "run_check", "simulate",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pytest_cpsprop' has no attribute {name!r}")
    # Not cached in globals(): the submodule in sys.modules stays the one source
    # of truth even when a test harness drops and re-imports it.
    return getattr(import_module(f"{__name__}.{module}"), name)
