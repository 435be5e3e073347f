"""The ``stl`` marker: what a test asks the plugin to check.

``@pytest.mark.stl(property, system="fixture", max_examples=..., ...)``. The
marker is read and checked when the test is collected, so a typo in a keyword
or a malformed property fails before any simulation runs, with a message that
names the argument.
"""

from __future__ import annotations

import builtins
import math
from dataclasses import dataclass
from typing import Any

from .errors import CpsError
from .extras import SEARCHES

SIGNATURE = ("stl(property, *, system, max_examples=None, conformance=None, "
             "full_timeout=None, escalate=True, escalate_budget=None, margin=None, "
             "search=None, name=None, shrink=True, horizon=None): check an STL property of "
             "the System returned by the fixture named `system`: search its surrogate "
             "for a violation, shrink it, and confirm it on the full model")


class MarkerError(CpsError):
    """The stl marker is used wrongly."""


@dataclass(frozen=True)
class StlSpec:
    property: str
    system: str
    max_examples: int | None = None
    conformance: int | None = None
    full_timeout: float | None = None
    escalate: bool = True
    escalate_budget: int | None = None
    margin: float | None = None
    search: str | None = None
    name: str | None = None
    shrink: bool = True
    horizon: str | None = None

    # builtins.property: in this class body the field above names `property`
    @builtins.property
    def label(self) -> str:
        return self.name or self.property


_KEYWORDS = {
    "system": "the name of a fixture returning a pytest_cpsprop.System",
    "max_examples": "a positive integer",
    "conformance": "a non-negative integer",
    "full_timeout": "a positive number of seconds",
    "escalate": "True or False",
    "escalate_budget": "a non-negative integer (near misses escalated to the full model)",
    "margin": "a non-negative number (the transference margin)",
    "search": "one of " + ", ".join(repr(m) for m in SEARCHES),
    "name": "a short name for reports",
    "shrink": "True or False (False: stop at the first violation, unshrunk)",
    "horizon": "'extend' or 'truncate' (a property horizon past the mission: extend the "
               "run, or judge truncated windows)",
}


def parse_marker(mark: Any) -> StlSpec:
    """Check a ``pytest.Mark`` named stl and return what it asks for."""
    args, kwargs = mark.args, dict(mark.kwargs)
    if "property" in kwargs:
        args = (kwargs.pop("property"), *args)
    if len(args) != 1:
        raise MarkerError(f"stl marker takes exactly one positional argument, the STL "
                          f"property; got {len(args)}")
    text = args[0]
    if not isinstance(text, str) or not text.strip():
        raise MarkerError(f"stl marker: the property must be a non-empty string, "
                          f"got {text!r}")
    unknown = sorted(set(kwargs) - set(_KEYWORDS))
    if unknown:
        raise MarkerError(
            f"stl marker: unknown keyword argument(s) {', '.join(unknown)}; "
            f"accepted: {', '.join(sorted(_KEYWORDS))}")
    if "system" not in kwargs:
        raise MarkerError("stl marker: system= is required (the name of a fixture that "
                          "returns a pytest_cpsprop.System)")
    system = kwargs["system"]
    if not isinstance(system, str) or not system.isidentifier():
        raise MarkerError(f"stl marker: system must be {_KEYWORDS['system']}, "
                          f"got {system!r}")
    return StlSpec(
        property=text.strip(),
        system=system,
        max_examples=_int(kwargs, "max_examples", minimum=1),
        conformance=_int(kwargs, "conformance", minimum=0),
        full_timeout=_positive(kwargs, "full_timeout"),
        escalate=_bool(kwargs, "escalate"),
        escalate_budget=_int(kwargs, "escalate_budget", minimum=0),
        margin=_non_negative(kwargs, "margin"),
        search=_search(kwargs),
        name=_name(kwargs),
        shrink=_bool(kwargs, "shrink"),
        horizon=_horizon(kwargs),
    )


def _horizon(kwargs: dict) -> str | None:
    v = kwargs.get("horizon")
    if v is not None and v not in ("extend", "truncate"):
        raise MarkerError(f"stl marker: horizon must be {_KEYWORDS['horizon']}, got {v!r}")
    return v


def _int(kwargs: dict, key: str, minimum: int) -> int | None:
    if key not in kwargs or kwargs[key] is None:
        return None
    v = kwargs[key]
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise MarkerError(f"stl marker: {key} must be {_KEYWORDS[key]}, got {v!r}")
    return v


def _positive(kwargs: dict, key: str) -> float | None:
    if key not in kwargs or kwargs[key] is None:
        return None
    v = kwargs[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0) \
            or not math.isfinite(v):
        raise MarkerError(f"stl marker: {key} must be {_KEYWORDS[key]}, got {v!r}")
    return float(v)


def _non_negative(kwargs: dict, key: str) -> float | None:
    if key not in kwargs or kwargs[key] is None:
        return None
    v = kwargs[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v >= 0) \
            or not math.isfinite(v):
        raise MarkerError(f"stl marker: {key} must be {_KEYWORDS[key]}, got {v!r}")
    return float(v)


def _bool(kwargs: dict, key: str) -> bool:
    v = kwargs.get(key, True)
    if not isinstance(v, bool):
        raise MarkerError(f"stl marker: {key} must be {_KEYWORDS[key]}, got {v!r}")
    return v


def _search(kwargs: dict) -> str | None:
    v = kwargs.get("search")
    if v is not None and v not in SEARCHES:
        raise MarkerError(f"stl marker: search must be {_KEYWORDS['search']}, got {v!r}")
    return v


def _name(kwargs: dict) -> str | None:
    v = kwargs.get("name")
    if v is not None and (not isinstance(v, str) or not v.strip()):
        raise MarkerError(f"stl marker: name must be {_KEYWORDS['name']}, got {v!r}")
    return v
