"""pytest-cpsprop: property-scoped testing of cyber-physical systems.

Mark a test with ``@pytest.mark.stl("<STL property>", system="<fixture>")``;
the plugin slices the system for the property, falsifies the property on a
cheap surrogate with Hypothesis, shrinks the counterexample, and confirms it
on the full model.

The public names below are loaded lazily, so that importing the package (as
pytest does when it loads the plugin) stays cheap. The reduction helpers live
in ``pytest_cpsprop.reduction`` and the fidelity check in
``pytest_cpsprop.fidelity`` (a module and a function of the same name, so it
is not re-exported here).
"""

from __future__ import annotations

__version__ = "0.1.0"

_EXPORTS = {
    "Component": "system", "System": "system", "Trace": "system", "Schedule": "system",
    "Forecast": "skipping",
    "Space": "space", "Float": "space", "Int": "space", "Choice": "space",
    "Order": "space",
    "Slice": "slicing",
    "CpsResult": "results", "Verdict": "results",
    "parse": "stl", "Property": "stl",
    "CpsError": "errors", "PropertyError": "errors", "SystemDefinitionError": "errors",
    "SpaceError": "errors", "SimulationError": "errors", "TraceError": "errors",
    "SimulationTimeout": "errors", "ReductionError": "errors",
    "ConfirmedViolation": "session", "SurrogateMismatch": "session",
    "MissedViolation": "session", "PropertyViolation": "session",
    "FullModelFault": "session", "SurrogateOnlyViolation": "session",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pytest_cpsprop' has no attribute {name!r}")
    from importlib import import_module

    # Not cached in globals(): the submodule in sys.modules stays the one source
    # of truth even when a test harness drops and re-imports it.
    return getattr(import_module(f"{__name__}.{module}"), name)
