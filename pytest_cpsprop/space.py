"""The configuration space a search explores.

A configuration is one point of the space: initial state, mission and
controller parameters, input signals. Parameters are bounded floats, bounded
integers, finite choices or time-varying input signals (:class:`Signal`: a
list of control-point values, which the System turns into a signal on the
bus), and numbers may be ordered (``min_deploy_alt <= max_deploy_alt``).

Ordering constraints are satisfied by construction: parameters are drawn in
the order of the constraint graph and each one's range is narrowed by what
was already drawn and by what its successors can still reach. Rejection
sampling would starve Hypothesis on tight orders; construction also keeps
shrinking inside the space.

Spaces can be written in Python or in YAML (``safe_load`` only):

.. code-block:: yaml

    parameters:
      battery0: {type: float, low: 0.05, high: 1.0, unit: "1"}
      min_deploy_alt: {type: float, low: 5, high: 100, unit: m}
      max_deploy_alt: {type: float, low: 5, high: 150, unit: m}
      patched: {type: choice, options: [false, true]}
      wind: {type: signal, low: -3, high: 3, points: 10, interpolation: pchip}
    constraints:
      - min_deploy_alt <= max_deploy_alt

Hypothesis is imported only when a strategy is asked for.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest_cpsprop.plainyaml as plainyaml

from .errors import SpaceError
from .results import plain

if TYPE_CHECKING:
    import random

    from hypothesis.strategies import SearchStrategy

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: how a Signal's value between control points is made
INTERPOLATIONS = ("piecewise-constant", "linear", "pchip")

#: times closer than this (seconds) are the same instant: a tick computed as
#: ``tick / rate`` and a control time computed as ``k * span / n`` may differ
#: in their last bits
TIME_EPS = 1e-9
_CONSTRAINT = re.compile(r"^\s*([A-Za-z_]\w*)\s*(<=|>=)\s*([A-Za-z_]\w*)\s*$")


@dataclass(frozen=True)
class Param:
    """Base of the parameter kinds; ``default`` is used when a config omits it."""

    name: str

    def _check_name(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise SpaceError(f"parameter name {self.name!r} is not an identifier")

    @property
    def fallback(self) -> Any:
        """The value a configuration that omits the parameter takes."""
        raise NotImplementedError

    def contains(self, value: Any) -> bool:
        """Whether ``value`` is one of the parameter's values."""
        raise NotImplementedError


class _Range(Param):
    """Shared checks of the numeric kinds: bounds of the right type, low <= high,
    a default inside."""

    # Fields of the dataclass subclasses (this class is not a dataclass itself,
    # so the annotations declare their types and add no field).
    low: float
    high: float
    default: float | None

    _word = "number"

    def _is_value(self, v: Any) -> bool:
        raise NotImplementedError

    def _accepts(self, v: Any) -> bool:
        raise NotImplementedError

    def __post_init__(self) -> None:
        self._check_name()
        for bound in ("low", "high"):
            v = getattr(self, bound)
            if not self._is_value(v):
                raise SpaceError(f"parameter {self.name!r}: {bound} must be {self._word}, "
                                 f"got {v!r}")
        if self.low > self.high:
            raise SpaceError(f"parameter {self.name!r}: low {self.low} > high {self.high}")
        if self.default is not None and not self.low <= self.default <= self.high:
            raise SpaceError(f"parameter {self.name!r}: default {self.default} is outside "
                             f"[{self.low}, {self.high}]")

    @property
    def fallback(self) -> Any:
        return self.default if self.default is not None else self.low

    def contains(self, value: Any) -> bool:
        return self._accepts(value) and self.low <= value <= self.high


@dataclass(frozen=True)
class Float(_Range):
    low: float = 0.0
    high: float = 1.0
    default: float | None = None
    unit: str = ""
    _word = "a finite number"

    def _is_value(self, v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    def _accepts(self, v: Any) -> bool:  # an integer is a fine float value
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    @property
    def fallback(self) -> float:
        return float(super().fallback)


@dataclass(frozen=True)
class Int(_Range):
    low: int = 0
    high: int = 1
    default: int | None = None
    unit: str = ""
    _word = "an integer"

    def _is_value(self, v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    _accepts = _is_value


@dataclass(frozen=True)
class Choice(Param):
    options: tuple = ()
    default: Any = None

    def __post_init__(self) -> None:
        self._check_name()
        object.__setattr__(self, "options", tuple(self.options))
        if not self.options:
            raise SpaceError(f"parameter {self.name!r}: a choice needs at least one option")
        if self.default is not None and self.default not in self.options:
            raise SpaceError(f"parameter {self.name!r}: default {self.default!r} is not "
                             f"one of {list(self.options)}")

    @property
    def fallback(self) -> Any:
        return self.default if self.default is not None else self.options[0]

    def contains(self, value: Any) -> bool:
        return any(value == o and type(value) is type(o) for o in self.options)

    def match(self, value: Any) -> Any:
        """The option a stored ``value`` stands for: YAML keeps plain values, so
        a numpy float comes back a float and a tuple a list. ``value`` itself
        when no option matches (the space then says it does not fit)."""
        if self.contains(value):
            return value
        stored = plain(value)
        for o in self.options:
            p = plain(o)
            if p == stored and type(p) is type(stored):
                return o
        return value


@dataclass(frozen=True)
class Signal(Param):
    """A time-varying input: control-point values in ``[low, high]``, interpolated.

    The control points are ``points`` (a count, spread evenly over the
    System's duration) or ``times`` (explicit, in seconds, increasing, the
    first at 0 or later). A configuration holds the control-point values, a
    list of floats; the System puts the interpolated signal on the bus under
    the parameter's name (``inputs.py``), so components read it like any
    other signal.

    ``interpolation``: ``piecewise-constant`` (each value holds until the next
    control time; with a count, ``points`` pieces of ``duration / points``
    seconds), ``linear`` or ``pchip`` (monotone cubic: no overshoot between
    points; with a count, the first point at 0 and the last at ``duration``).
    Before the first control time the first value holds, after the last the
    last. ``dwell`` (piecewise-constant only): the least time, in seconds,
    between two changes of value; a change that would come sooner is held
    back, in every configuration the space makes or repairs.

    ``span`` is the duration a count of points is spread over; the System
    sets it to its own duration, so it is rarely given by hand.
    """

    low: float = 0.0
    high: float = 1.0
    points: int | None = None
    times: tuple[float, ...] | None = None
    interpolation: str = "piecewise-constant"
    dwell: float = 0.0
    default: float | None = None
    unit: str = ""
    span: float | None = None

    def __post_init__(self) -> None:
        self._check_name()
        where = f"signal {self.name!r}"
        for key in ("low", "high", "dwell"):
            v = getattr(self, key)
            if not _finite(v):
                raise SpaceError(f"{where}: {key} must be a finite number, got {v!r}")
        if self.low > self.high:
            raise SpaceError(f"{where}: low {self.low} > high {self.high}")
        if self.default is not None and not (_finite(self.default)
                                             and self.low <= self.default <= self.high):
            raise SpaceError(f"{where}: default {self.default!r} is outside "
                             f"[{self.low}, {self.high}]")
        if (self.points is None) == (self.times is None):
            raise SpaceError(f"{where}: give either points (a count, spread evenly over "
                             f"the run) or times (the control times in seconds)")
        if self.points is not None and (isinstance(self.points, bool)
                                        or not isinstance(self.points, int)
                                        or self.points < 1):
            raise SpaceError(f"{where}: points must be a positive integer, "
                             f"got {self.points!r}")
        if self.times is not None:
            times = self.times
            if isinstance(times, (str, bytes)) or not isinstance(times, Sequence) \
                    or not times or not all(_finite(t) for t in times):
                raise SpaceError(f"{where}: times must be a non-empty list of numbers "
                                 f"(seconds), got {times!r}")
            times = tuple(float(t) for t in times)
            if times[0] < 0 or any(b <= a for a, b in pairwise(times)):
                raise SpaceError(f"{where}: times must be increasing and not negative, "
                                 f"got {list(times)}")
            object.__setattr__(self, "times", times)
        if self.interpolation not in INTERPOLATIONS:
            raise SpaceError(f"{where}: interpolation must be one of "
                             f"{', '.join(INTERPOLATIONS)}, got {self.interpolation!r}")
        if self.dwell < 0:
            raise SpaceError(f"{where}: dwell must be >= 0 seconds, got {self.dwell!r}")
        if self.dwell > 0 and self.interpolation != "piecewise-constant":
            raise SpaceError(f"{where}: dwell applies to piecewise-constant signals only "
                             f"(a {self.interpolation} signal has no discontinuities)")
        if self.span is not None and not (_finite(self.span) and self.span > 0):
            raise SpaceError(f"{where}: span must be a positive number of seconds, "
                             f"got {self.span!r}")

    @property
    def size(self) -> int:
        """The number of control points (the length of a value)."""
        return self.points if self.times is None else len(self.times)  # type: ignore[return-value]

    def control_times(self) -> tuple[float, ...]:
        """The control times in seconds (a count needs ``span``: a System sets it)."""
        if self.times is not None:
            return self.times
        if self.span is None:
            raise SpaceError(f"signal {self.name!r}: points={self.points} are spread over "
                             f"the run, whose length is not known here; use the space in "
                             f"a System (which sets span to its duration) or give span=")
        n = self.size
        if self.interpolation == "piecewise-constant":
            return tuple(k * self.span / n for k in range(n))
        if n == 1:
            return (0.0,)
        return tuple(k * self.span / (n - 1) for k in range(n))

    def over(self, duration: float) -> Signal:
        """This signal with a count of points spread over ``duration`` seconds."""
        if self.times is not None or self.span is not None:
            return self
        return replace(self, span=float(duration))

    @property
    def fallback(self) -> list[float]:
        level = self.default if self.default is not None else self.low
        return [float(level)] * self.size

    def contains(self, value: Any) -> bool:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) \
                or len(value) != self.size:
            return False
        if not all(_finite(v) and self.low <= v <= self.high for v in value):
            return False
        return self.dwell == 0 or self.held(list(value)) == list(value)

    def match(self, value: Any) -> Any:
        """A stored value as the list of floats it stands for (YAML may give an
        integer for a float); ``value`` itself when it is not a list of numbers."""
        if isinstance(value, (list, tuple)) and all(_finite(v) for v in value):
            return [float(v) for v in value]
        return value

    def held(self, values: list[float]) -> list[float]:
        """``values`` with every change that comes sooner than ``dwell`` after the
        previous change held back (the previous value kept)."""
        if self.dwell == 0 or len(values) < 2:
            return values
        times = self.control_times()
        out = [values[0]]
        changed = times[0]
        for t, v in zip(times[1:], values[1:], strict=True):
            if v != out[-1] and t - changed >= self.dwell - TIME_EPS:
                changed = t
                out.append(v)
            else:
                out.append(out[-1])
        return out

    def repaired(self, value: Any) -> list[float]:
        """``value`` clamped into the range with the dwell applied (the fallback
        when it is not a list of the right length)."""
        if not isinstance(value, (list, tuple)) or len(value) != self.size \
                or not all(_finite(v) for v in value):
            return self.fallback
        return self.held([float(min(max(v, self.low), self.high)) for v in value])

    def strategy(self) -> SearchStrategy[list[float]]:
        """Control-point values, encoded so that shrinking simplifies the signal.

        The first value is drawn in the range; each later point first draws
        whether it changes (an integer in 0..3, where 0, the value Hypothesis
        shrinks towards, holds the previous value), then its value. So a
        shrunk counterexample has as few changes as still violate, down to a
        constant signal, and the first value moves towards ``low`` (or 0).
        A change that would break the dwell is not drawn at all.
        """
        from hypothesis import strategies as st

        level = st.floats(min_value=float(self.low), max_value=float(self.high),
                          allow_nan=False, allow_infinity=False)
        times = self.control_times() if self.dwell > 0 else None

        @st.composite
        def values(draw: st.DrawFn) -> list[float]:
            out = [draw(level)]
            changed = 0.0 if times is None else times[0]
            for k in range(1, self.size):
                if times is not None and times[k] - changed < self.dwell - TIME_EPS:
                    out.append(out[-1])
                    continue
                if draw(st.integers(min_value=0, max_value=3)) == 0:
                    out.append(out[-1])
                    continue
                v = draw(level)
                if times is not None and v != out[-1]:
                    changed = times[k]
                out.append(v)
            return out

        return values()

    def sample(self, rng: random.Random, boundary: float = 0.0) -> list[float]:
        """Each control point uniform in the range (or, with probability
        ``boundary``, at one of its ends), the dwell applied."""
        values = [rng.choice((self.low, self.high)) if rng.random() < boundary
                  else rng.uniform(self.low, self.high) for _ in range(self.size)]
        return self.held([float(v) for v in values])


@dataclass(frozen=True)
class Order:
    """``lower <= upper`` between two numeric parameters."""

    lower: str
    upper: str

    @classmethod
    def parse(cls, text: str) -> Order:
        m = _CONSTRAINT.match(text) if isinstance(text, str) else None
        if not m:
            raise SpaceError(f"constraint {text!r} is not of the form 'a <= b' or 'a >= b'")
        a, op, b = m.groups()
        return cls(a, b) if op == "<=" else cls(b, a)

    def __str__(self) -> str:
        return f"{self.lower} <= {self.upper}"


@dataclass(frozen=True)
class Space:
    """Parameters plus ordering constraints; the domain of a search."""

    params: tuple[Param, ...]
    constraints: tuple[Order, ...] = field(default=())
    source: str = ""
    # derived from the above by __init__: the draw order and the reachable ranges
    _order: tuple[str, ...] = field(init=False, repr=False, compare=False)
    _bounds: dict[str, tuple[float, float]] = field(init=False, repr=False, compare=False)

    def __init__(self, params: Iterable[Param], constraints: Iterable[Order | str] = (),
                 source: str = "") -> None:
        params = tuple(params)
        orders = tuple(c if isinstance(c, Order) else Order.parse(c) for c in constraints)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "constraints", orders)
        object.__setattr__(self, "source", source)
        self._validate()
        object.__setattr__(self, "_order", _draw_order(self))
        object.__setattr__(self, "_bounds", _reachable_bounds(self))

    # -- construction from data ----------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "") -> Space:
        where = f" in {source}" if source else ""
        if not isinstance(data, Mapping):
            raise SpaceError(f"a space{where} must be a mapping with 'parameters', "
                             f"got {type(data).__name__}")
        unknown = set(data) - {"parameters", "constraints"}
        if unknown:
            raise SpaceError(f"unknown key(s) {sorted(unknown)} in space{where}; "
                             f"expected 'parameters' and 'constraints'")
        raw = data.get("parameters") or {}
        if not isinstance(raw, Mapping):
            raise SpaceError(f"'parameters'{where} must map names to definitions")
        params = [_param_from_dict(name, spec, where) for name, spec in raw.items()]
        constraints = data.get("constraints") or []
        if isinstance(constraints, str) or not isinstance(constraints, Sequence):
            raise SpaceError(f"'constraints'{where} must be a list of 'a <= b' strings")
        return cls(params, constraints, source=source)

    @classmethod
    def from_yaml(cls, path: str | Path) -> Space:
        """Load a space from a YAML file; only plain YAML is accepted (safe_load)."""
        import yaml

        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise SpaceError(f"cannot read space file {path}: {exc}") from exc
        try:
            data = plainyaml.load(text)
        except plainyaml.AliasError as exc:
            raise SpaceError(f"space file {path}, {exc}") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = f", line {mark.line + 1} column {mark.column + 1}" if mark else ""
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise SpaceError(f"space file {path}{line}: {problem} (only plain YAML is "
                             f"accepted: no python tags)") from None
        return cls.from_dict(data or {}, source=str(path))

    # -- queries ----------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def defaults(self) -> dict[str, Any]:
        """A valid configuration made of defaults, clamped to satisfy the orders."""
        config: dict[str, Any] = {}
        for name in self._order:
            p = self[name]
            value = p.fallback
            if isinstance(p, (Float, Int)):
                lo, hi = self._range(name, config)
                value = min(max(value, lo), hi)
            config[name] = value
        return {n: config[n] for n in self.names}

    def complete(self, config: Mapping[str, Any]) -> dict[str, Any]:
        """``config`` with missing parameters filled from defaults, then checked."""
        unknown = set(config) - set(self.names)
        if unknown:
            raise SpaceError(f"configuration has unknown parameter(s) {sorted(unknown)}; "
                             f"the space declares {', '.join(self.names)}")
        names = self.names
        if all(n in config for n in names):   # the search's configurations are whole
            full = {n: config[n] for n in names}
        else:
            full = {**self.defaults(), **dict(config)}
        self.check(full)
        return full

    def fixed(self) -> dict[str, Any]:
        """Parameters that can take one value only (a one-option choice, low == high).

        Such a parameter describes how the system is built (which controller
        version, which airframe), not the scenario.
        """
        out: dict[str, Any] = {}
        for p in self.params:
            if isinstance(p, Choice) and len(p.options) == 1:
                out[p.name] = p.options[0]
            elif isinstance(p, (Float, Int)) and p.low == p.high:
                out[p.name] = p.low
            elif isinstance(p, Signal) and p.low == p.high:
                out[p.name] = p.fallback
        return out

    def bound(self, duration: float) -> Space:
        """This space with each Signal's count of points spread over ``duration``
        (the System's); the space itself when nothing changes."""
        params = tuple(p.over(duration) if isinstance(p, Signal) else p for p in self.params)
        if params == self.params:
            return self
        return Space(params, self.constraints, source=self.source)

    def adapt(self, config: Mapping[str, Any]) -> dict[str, Any]:
        """A stored configuration, replayed against this (possibly newer) space.

        Fixed parameters take the space's value, since they describe the system
        under test rather than the scenario; parameters the space no longer
        declares are dropped; the rest must still fit.
        """
        declared = set(self.names)   # once: a store replays thousands of these
        kept = {k: v for k, v in config.items() if k in declared}
        for name, value in kept.items():
            p = self[name]
            if isinstance(p, (Choice, Signal)):
                kept[name] = p.match(value)
        return self.complete({**kept, **self.fixed()})

    def repair(self, config: Mapping[str, Any]) -> dict[str, Any]:
        """``config`` with every number clamped into the range the orders leave it.

        Used by searches that move parameters themselves (robustness descent):
        the result is always a valid configuration, the nearest along each axis.
        """
        out: dict[str, Any] = {}
        for name in self._order:
            p = self[name]
            value = config[name]
            if isinstance(p, Choice):
                out[name] = value if p.contains(value) else p.fallback
                continue
            if isinstance(p, Signal):
                out[name] = p.repaired(value)
                continue
            lo, hi = self._range(name, out)
            value = min(max(value, lo), hi)
            out[name] = round(value) if isinstance(p, Int) else float(value)
        return {n: out[n] for n in self.names}

    def check(self, config: Mapping[str, Any]) -> None:
        for p in self.params:
            if not p.contains(config[p.name]):
                raise SpaceError(f"parameter {p.name!r}: value {config[p.name]!r} is "
                                 f"outside the space ({_describe(p)})")
        for c in self.constraints:
            if not config[c.lower] <= config[c.upper]:
                raise SpaceError(f"configuration breaks constraint {c}: "
                                 f"{config[c.lower]!r} > {config[c.upper]!r}")

    # -- generation --------------------------------------------------------------
    def strategy(self, fixed: Mapping[str, Any] | None = None
                 ) -> SearchStrategy[dict[str, Any]]:
        """A Hypothesis strategy of configurations (dicts), valid by construction.

        Parameters in ``fixed`` are held at the given values (the search over a
        slice holds what the slice does not use at its defaults).
        """
        from hypothesis import strategies as st

        held = dict(fixed or {})

        @st.composite
        def configs(draw: st.DrawFn) -> dict[str, Any]:
            config: dict[str, Any] = {}
            for name in self._order:
                if name in held:
                    config[name] = held[name]
                else:
                    config[name] = draw(self._param_strategy(name, config))
            return {n: config[n] for n in self.names}

        return configs()

    def _param_strategy(self, name: str, config: Mapping[str, Any]) -> SearchStrategy[Any]:
        from hypothesis import strategies as st

        p = self[name]
        if isinstance(p, Choice):
            return st.sampled_from(p.options)
        if isinstance(p, Signal):
            return p.strategy()
        lo, hi = self._range(name, config)
        if isinstance(p, Int):
            return st.integers(min_value=math.ceil(lo), max_value=math.floor(hi))
        return st.floats(min_value=float(lo), max_value=float(hi),
                         allow_nan=False, allow_infinity=False)

    def _range(self, name: str, config: Mapping[str, Any]) -> tuple[float, float]:
        """Range for ``name`` given the parameters already drawn."""
        lo, hi = self._bounds[name]
        for c in self.constraints:
            if c.upper == name and c.lower in config:
                lo = max(lo, config[c.lower])
            if c.lower == name and c.upper in config:
                hi = min(hi, config[c.upper])
        return lo, hi

    def sample(self, rng: random.Random, *, boundary: float = 0.0,
               fixed: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """A configuration from ``rng`` (a ``random.Random``): uniform, or with
        probability ``boundary`` per parameter at an end of its current range."""
        config: dict[str, Any] = {}
        held = dict(fixed or {})
        for name in self._order:
            p = self[name]
            if name in held:
                config[name] = held[name]
                continue
            if isinstance(p, Choice):
                config[name] = rng.choice(p.options)
                continue
            if isinstance(p, Signal):
                config[name] = p.sample(rng, boundary)
                continue
            lo, hi = self._range(name, config)
            value = rng.choice((lo, hi)) if rng.random() < boundary else rng.uniform(lo, hi)
            if isinstance(p, Int):
                value = rng.randint(math.ceil(lo), math.floor(hi)) \
                    if value not in (lo, hi) else int(value)
            config[name] = value
        return {n: config[n] for n in self.names}

    # -- validation ---------------------------------------------------------------
    def _validate(self) -> None:
        where = f" ({self.source})" if self.source else ""
        if not self.params:
            raise SpaceError(f"the configuration space{where} is empty: declare at least "
                             f"one parameter")
        names = [p.name for p in self.params]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise SpaceError(f"parameter(s) {sorted(dup)} declared twice{where}")
        for c in self.constraints:
            for n in (c.lower, c.upper):
                if n not in names:
                    raise SpaceError(f"constraint {c}{where} names unknown parameter {n!r}")
                if isinstance(self[n], (Choice, Signal)):
                    kind = "a choice" if isinstance(self[n], Choice) else "a signal"
                    raise SpaceError(f"constraint {c}{where}: parameter {n!r} is {kind}, "
                                     f"orders apply to numbers only")
            if c.lower == c.upper:
                raise SpaceError(f"constraint {c}{where} relates {c.lower!r} to itself")


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _describe(p: Param) -> str:
    if isinstance(p, Choice):
        return f"one of {list(p.options)}"
    if isinstance(p, Signal):
        dwell = f", changes at least {p.dwell:g} s apart" if p.dwell else ""
        return f"a list of {p.size} numbers in [{p.low}, {p.high}]{dwell}"
    if isinstance(p, _Range):
        return f"[{p.low}, {p.high}]"
    return repr(p)


def _param_from_dict(name: Any, spec: Any, where: str) -> Param:
    if not isinstance(spec, Mapping):
        raise SpaceError(f"parameter {name!r}{where}: expected a mapping with 'type', "
                         f"got {spec!r}")
    spec = dict(spec)
    kind = spec.pop("type", "float")
    try:
        if kind == "float":
            return Float(name, **spec)
        if kind in ("int", "integer"):
            return Int(name, **spec)
        if kind == "choice":
            return Choice(name, **spec)
        if kind == "signal":
            return Signal(name, **spec)
    except TypeError as exc:
        raise SpaceError(f"parameter {name!r}{where}: {exc}") from None
    raise SpaceError(f"parameter {name!r}{where}: unknown type {kind!r} "
                     f"(float, int, choice or signal)")


def _draw_order(space: Space) -> tuple[str, ...]:
    """Parameters in topological order of the constraints; a cycle is refused."""
    succ: dict[str, list[str]] = {n: [] for n in space.names}
    for c in space.constraints:
        succ[c.lower].append(c.upper)
    order: list[str] = []
    state: dict[str, int] = {}

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cycle = [*path[path.index(n):], n]
            raise SpaceError("contradictory ordering constraints: "
                             + " <= ".join(cycle) + " is a cycle")
        state[n] = 1
        for m in succ[n]:
            visit(m, [*path, n])
        state[n] = 2
        order.append(n)

    for n in space.names:
        visit(n, [])
    return tuple(reversed(order))


def _reachable_bounds(space: Space) -> dict[str, tuple[float, float]]:
    """Tighten each numeric range by its order neighbours; empty range -> error.

    lower bounds propagate forward (a <= b lifts b's low to a's low) and upper
    bounds backward, so whatever is drawn first always leaves room for the rest.
    """
    bounds = {p.name: (p.low, p.high) for p in space.params if isinstance(p, _Range)}
    order = space._order
    for n in order:
        for c in space.constraints:
            if c.lower == n:
                lo, hi = bounds[c.upper]
                bounds[c.upper] = (max(lo, bounds[n][0]), hi)
    for n in reversed(order):
        for c in space.constraints:
            if c.upper == n:
                lo, hi = bounds[c.lower]
                bounds[c.lower] = (lo, min(hi, bounds[n][1]))
    for name, (lo, hi) in bounds.items():
        if lo > hi:
            raise SpaceError(f"parameter {name!r}: the ordering constraints leave no "
                             f"value (needs >= {lo} and <= {hi})")
    return bounds
