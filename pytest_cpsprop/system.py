"""The system model: components on a signal bus, run by a multi-rate scheduler.

A cyber-physical system is described once, as the real controller code and
the plant, split into components that declare what they read, what they write
and which configuration parameters they use. That declaration is what makes
property-guided reduction possible: the slice (see ``slicing.py``) is computed
from it, and the same component objects run in the surrogate and in the full
model, so a controller patch is tested as written.

This module imports only the standard library at load time; numpy is imported
when a trace is built, so describing a System in a conftest stays cheap.
"""

from __future__ import annotations

import functools
import math
import time as _time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

from .errors import SimulationError, SimulationTimeout, SystemDefinitionError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from .skipping import Forecast
    from .slicing import Slice
    from .space import Space

FULL = "full"
SURROGATE = "surrogate"


class Component:
    """One piece of the system: a controller, an estimator, a plant.

    Subclasses set the class attributes and implement :meth:`step` (and
    usually :meth:`reset`):

    ``reads`` / ``writes``
        Names of the bus signals the component reads and writes. The slice is
        computed from these, so they must be complete.
    ``params``
        Configuration parameters the component uses (names in the Space).
    ``rate``
        Step rate in Hz. Every rate in a system divides the fastest one.
    ``state``
        Names of the component's internal state variables; only used to report
        the state dimension of a slice.
    ``feedthrough``
        True when the outputs of a step depend on the inputs of the same step
        (a controller). A plant integrates its inputs and writes its new state,
        which readers see on their next step: set ``feedthrough = False``; that
        is what breaks a control loop's cycle.
    """

    name: str = ""
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    params: tuple[str, ...] = ()
    rate: float = 48.0
    state: tuple[str, ...] = ()
    feedthrough: bool = True

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float] | None:
        """Prepare a run for ``config``; return initial values of ``writes``."""
        return None

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float] | None:
        """Advance one step of ``1 / rate`` seconds at time ``t``.

        Read inputs from ``bus``; return a mapping of (some of) ``writes``.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release resources held by the component (a physics client, files)."""

    # -- optional: skipping ahead (see skipping.py) ----------------------
    def forecast(self, t: "np.ndarray", inputs: Mapping[str, "np.ndarray"]
                 ) -> "Forecast | None":
        """The outputs of the next ``len(t)`` steps at once, without changing state.

        ``t`` holds the step times and ``inputs`` one value per step of each
        signal in ``reads``. Return a :class:`~pytest_cpsprop.skipping.Forecast`
        (every signal in ``writes`` as an array, and a ``commit(m)`` that
        applies the first ``m`` steps), or None to be stepped instead. Offer
        it for a plant or an integrator; it must agree with :meth:`step`.
        """
        return None

    def quiet(self, t: "np.ndarray", inputs: Mapping[str, "np.ndarray"]) -> int:
        """How many of the next ``len(t)`` steps would write nothing and change
        no state, given one value per step of each signal in ``reads``.

        Offer it for a discrete component (a mode machine, a latch, a
        monitor) so that the scheduler can skip the ticks on which it idles;
        it must agree with :meth:`step`.
        """
        return 0

    # -- helpers the scheduler relies on ---------------------------------
    @property
    def label(self) -> str:
        return self.name or type(self).__name__

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.label!r}>"


@dataclass
class Trace:
    """Sampled signals of one run, at a fixed period, plus the run's facts."""

    period: float
    signals: dict[str, "np.ndarray"]
    config: dict[str, Any]
    fidelity: str
    components: tuple[str, ...]
    seconds: float = 0.0

    @property
    def times(self) -> "np.ndarray":
        import numpy as np

        n = len(next(iter(self.signals.values()))) if self.signals else 0
        return np.arange(n) * self.period

    def __len__(self) -> int:
        return len(next(iter(self.signals.values()))) if self.signals else 0


@dataclass
class System:
    """A set of components, a configuration space and a mission length.

    ``stand_ins`` maps the name of a full-fidelity component to a reduced
    stand-in (reduced-order physics, a reduced mode machine) that writes the
    same signals the property needs while reading fewer. The surrogate of a
    property runs the slice, taking stand-ins where they suffice; the full
    model runs every component at full fidelity.

    ``duration`` is the mission length in seconds: the interval on which a
    property is judged. Simulations run past it by the property's future
    horizon so that no verdict is an artifact of the trace ending.

    ``sample_rate`` is the rate (Hz) at which signals are recorded for the
    property; it defaults to the slowest component rate.

    ``margins`` optionally maps names to functions ``(config, trace) ->
    float`` that place a run in a margin space (distance to the controller's
    own decision boundaries); campaigns plot the first two.
    """

    components: Sequence[Component]
    space: "Space"
    duration: float
    stand_ins: Mapping[str, Component] = field(default_factory=dict)
    sample_rate: float | None = None
    name: str = "system"
    description: str = ""
    margins: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from .space import Space

        self.components = tuple(self.components)
        self.stand_ins = dict(self.stand_ins)
        if not isinstance(self.space, Space):
            self.space = Space.from_dict(self.space)
        _check_components(self.components, self.stand_ins, self.space)
        execution_order(self.components)  # an algebraic loop is a description error
        if not (isinstance(self.duration, (int, float)) and self.duration > 0
                and math.isfinite(self.duration)):
            raise SystemDefinitionError(
                f"System {self.name!r}: duration must be a positive number of seconds, "
                f"got {self.duration!r}")
        rates = [c.rate for c in self.components]
        if self.sample_rate is None:
            self.sample_rate = float(min(rates))
        _check_rates(self.name, [*self.components, *self.stand_ins.values()],
                     self.sample_rate)

    # -- structure ----------------------------------------------------------
    @property
    def signals(self) -> tuple[str, ...]:
        """Every signal some full-fidelity component writes, sorted."""
        return tuple(sorted({s for c in self.components for s in c.writes}))

    @property
    def period(self) -> float:
        return 1.0 / float(self.sample_rate)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.label == name:
                return c
        raise KeyError(name)

    def slice(self, spec: Any) -> "Slice":
        """The property slice for ``spec`` (an STL string or a parsed Property)."""
        from .slicing import compute_slice

        return compute_slice(self, spec)

    # -- running ------------------------------------------------------------
    def run_length(self, spec: Any) -> float:
        """Simulated seconds needed to judge ``spec`` over the whole mission.

        Unbounded future operators range over the mission (``duration``), and
        the run goes on for the property's future horizon past it plus one
        sample, so no verdict is an artifact of the trace ending.
        """
        from .stl import as_property

        return as_property(spec).bounded(self.duration).horizon() + self.period

    def simulate(self, config: Mapping[str, Any], *, fidelity: str = FULL,
                 spec: Any = None, seconds: float | None = None,
                 timeout: float | None = None) -> Trace:
        """Run the system once and return the recorded trace.

        ``fidelity`` is ``"full"`` (every component, full fidelity) or
        ``"surrogate"`` (the slice of ``spec``). ``seconds`` defaults to the
        mission duration plus the property's future horizon. ``config`` is
        completed with the space's defaults and checked against the space.
        """
        from .slicing import compute_slice

        full_config = self.space.complete(config)
        if fidelity == SURROGATE:
            if spec is None:
                raise ValueError("a surrogate run needs the property it is reduced for")
            components = compute_slice(self, spec).components
        elif fidelity == FULL:
            components = self.components
        else:
            raise ValueError(f"fidelity must be 'full' or 'surrogate', got {fidelity!r}")
        if seconds is None:
            seconds = self.duration
            if spec is not None:
                seconds = self.run_length(spec)
        return run(components, full_config, seconds=seconds,
                   sample_rate=float(self.sample_rate), fidelity=fidelity,
                   timeout=timeout)


# -- checks on the description ---------------------------------------------

def _check_components(components: Sequence[Component],
                      stand_ins: Mapping[str, Component], space: "Space") -> None:
    if not components:
        raise SystemDefinitionError("a System needs at least one component")
    seen: dict[str, Component] = {}
    writers: dict[str, str] = {}
    for c in components:
        if not isinstance(c, Component):
            raise SystemDefinitionError(
                f"components must be pytest_cpsprop.Component instances, got {c!r}")
        _check_declaration(c)
        if c.label in seen:
            raise SystemDefinitionError(f"two components are named {c.label!r}")
        seen[c.label] = c
        for s in c.writes:
            if s in writers:
                raise SystemDefinitionError(
                    f"signal {s!r} is written by both {writers[s]!r} and {c.label!r}")
            writers[s] = c.label
    for name, stand_in in stand_ins.items():
        if name not in seen:
            raise SystemDefinitionError(
                f"stand-in given for {name!r}, but no component has that name "
                f"(components: {', '.join(sorted(seen))})")
        if not isinstance(stand_in, Component):
            raise SystemDefinitionError(
                f"the stand-in for {name!r} must be a Component, got {stand_in!r}")
        _check_declaration(stand_in)
        extra = set(stand_in.writes) - set(seen[name].writes)
        if extra:
            raise SystemDefinitionError(
                f"stand-in {stand_in.label!r} for {name!r} writes {sorted(extra)}, "
                f"which {name!r} does not write; a stand-in writes a subset of "
                f"what it replaces")
    for c in [*components, *stand_ins.values()]:
        unwritten = [s for s in c.reads if s not in writers]
        if unwritten:
            raise SystemDefinitionError(
                f"component {c.label!r} reads {unwritten}, which no component writes "
                f"(signals written: {', '.join(sorted(writers))})")
    known = set(space.names)
    for c in [*components, *stand_ins.values()]:
        missing = [p for p in c.params if p not in known]
        if missing:
            raise SystemDefinitionError(
                f"component {c.label!r} uses parameters {missing} that the "
                f"configuration space does not declare (space: {', '.join(space.names)})")


def _check_declaration(c: Component) -> None:
    for attr in ("reads", "writes", "params", "state"):
        value = getattr(c, attr)
        if isinstance(value, str) or not all(isinstance(v, str) for v in value):
            raise SystemDefinitionError(
                f"component {c.label!r}: {attr} must be a tuple of names, got {value!r}")
    if not c.writes:
        raise SystemDefinitionError(f"component {c.label!r} writes no signal")
    rate = c.rate
    if not (isinstance(rate, (int, float)) and rate > 0 and math.isfinite(rate)):
        raise SystemDefinitionError(
            f"component {c.label!r}: rate must be a positive number of Hz, got {rate!r}")


def _check_rates(name: str, components: Iterable[Component], sample_rate: float) -> None:
    rates = [float(c.rate) for c in components] + [float(sample_rate)]
    base = max(rates)
    for c in components:
        if not _divides(c.rate, base):
            raise SystemDefinitionError(
                f"System {name!r}: component {c.label!r} runs at {c.rate} Hz, which "
                f"does not divide the fastest rate {base} Hz; the scheduler needs "
                f"every rate to divide the fastest one")
    if not _divides(sample_rate, base):
        raise SystemDefinitionError(
            f"System {name!r}: sample_rate {sample_rate} Hz does not divide the "
            f"fastest component rate {base} Hz")


def _divides(rate: float, base: float) -> bool:
    ratio = base / float(rate)
    return abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1


# -- the scheduler -----------------------------------------------------------

def execution_order(components: Sequence[Component]) -> list[Component]:
    """Order components so that each runs after the feedthrough writers it reads.

    Edges out of a non-feedthrough component (a plant) are dropped: its readers
    see the value of its previous step, which is how a closed loop is causal.
    A cycle that remains is an algebraic loop and cannot be scheduled.
    """
    writer = {s: c for c in components for s in c.writes}
    deps: dict[Component, set[Component]] = {c: set() for c in components}
    for c in components:
        for s in c.reads:
            w = writer.get(s)
            if w is not None and w is not c and w.feedthrough:
                deps[c].add(w)
    order: list[Component] = []
    done: set[Component] = set()
    visiting: list[Component] = []

    def visit(c: Component) -> None:
        if c in done:
            return
        if c in visiting:
            loop = visiting[visiting.index(c):] + [c]
            raise SystemDefinitionError(
                "algebraic loop (a cycle with no delay) through components "
                + " -> ".join(x.label for x in loop)
                + "; mark the component that integrates its inputs with feedthrough = False")
        visiting.append(c)
        for d in sorted(deps[c], key=lambda x: x.label):
            visit(d)
        visiting.pop()
        done.add(c)
        order.append(c)

    for c in components:
        visit(c)
    return order


def run(components: Sequence[Component], config: Mapping[str, Any], *,
        seconds: float, sample_rate: float, fidelity: str,
        timeout: float | None = None, record: Sequence[str] | None = None,
        skip_ahead: bool | None = None) -> Trace:
    """Run ``components`` once: ``Schedule(components, sample_rate).run(...)``."""
    return Schedule(components, sample_rate).run(
        config, seconds=seconds, fidelity=fidelity, timeout=timeout, record=record,
        skip_ahead=skip_ahead)


class Schedule:
    """When each component steps and when the bus is sampled, worked out once.

    The base tick is the fastest component rate; a component at a slower rate
    steps every ``base / rate`` ticks and holds its outputs in between. Signals
    are sampled every ``base / sample_rate`` ticks, after the tick's steps.
    A search runs the same slice thousands of times, so the execution order,
    the step table of one hyper-period and the skipping plan are computed
    here, once, and :meth:`run` only runs.
    """

    def __init__(self, components: Sequence[Component], sample_rate: float) -> None:
        self.ordered = execution_order(components)
        self.sample_rate = float(sample_rate)
        self.base = max([float(c.rate) for c in self.ordered] + [self.sample_rate])
        strides = [int(round(self.base / c.rate)) for c in self.ordered]
        self.record_stride = int(round(self.base / self.sample_rate))
        self.period = math.lcm(*strides, self.record_stride)
        self.table = [[(c, c.step) for c, k in zip(self.ordered, strides) if tick % k == 0]
                      for tick in range(self.period)]
        self.written = sorted({s for c in self.ordered for s in c.writes})
        self.unwritten = sorted({s for c in self.ordered for s in c.reads} - set(self.written))

    @functools.cached_property
    def planner(self) -> Any:
        """The skipping plan (``skipping.Planner``), or None when this schedule
        cannot skip ahead: several rates, a sample less often than every tick,
        or a component that offers neither ``forecast`` nor ``quiet``."""
        from .skipping import Planner

        return Planner.for_run(self.ordered, self.base) if self.period == 1 else None

    def run(self, config: Mapping[str, Any], *, seconds: float, fidelity: str,
            timeout: float | None = None, record: Sequence[str] | None = None,
            skip_ahead: bool | None = None) -> Trace:
        """Run for ``seconds`` and record the signals written (all, or ``record``).

        With ``skip_ahead`` a schedule that can skip ahead steps over its
        quiet stretches at once (``skipping.py``); ``skip_ahead=False`` steps
        every tick, the reference a skipping run must reproduce. By default
        surrogate runs skip and full runs step: the full model is the arbiter
        of every verdict, so it runs the plain definition.
        """
        if skip_ahead is None:
            skip_ahead = fidelity == SURROGATE
        return _Run(self, config, seconds, fidelity, timeout, record).go(skip_ahead)


class _Run:
    """One run of a Schedule: the bus, the recorded samples and the clock.

    The loops are the surrogate's hot path: they keep what they touch in
    local variables, and a sample is one C-level ``itemgetter`` call.
    """

    def __init__(self, schedule: Schedule, config: Mapping[str, Any], seconds: float,
                 fidelity: str, timeout: float | None, record: Sequence[str] | None) -> None:
        import operator

        self.s = schedule
        self.config = config
        self.seconds = seconds
        self.fidelity = fidelity
        self.timeout = timeout
        self.n_ticks = int(math.ceil(seconds * schedule.base - 1e-9))
        wanted = None if record is None else set(record)
        self.names = [s for s in schedule.written if wanted is None or s in wanted]
        self.sample = (operator.itemgetter(*self.names) if self.names
                       else (lambda bus: ()))
        self.bus: dict[str, float] = dict.fromkeys(schedule.written, 0.0)
        self.bus.update(dict.fromkeys(schedule.unwritten, 0.0))
        self.rows: list = []       # samples of ordinary ticks, one tuple each
        self.chunks: list = []     # samples as arrays: stretches, and rows flushed
        self.started = _time.perf_counter()

    def go(self, skip_ahead: bool) -> Trace:
        s = self.s
        try:
            first = self._checked_start()
            planner = s.planner if skip_ahead and first < self.n_ticks else None
            if planner is not None:
                self._skipping(planner, first)
            else:
                self._stepped(first)
        finally:
            for c in s.ordered:
                try:
                    c.close()
                except Exception:  # a failing cleanup must not hide the run's own error
                    pass
        return self._trace()

    # -- the loops ---------------------------------------------------------------
    def _checked_start(self) -> int:
        """Reset, then the first hyper-period, checking that components write
        what they declare. Returns the number of ticks run."""
        s, bus = self.s, self.bus
        current: Component | None = None
        t = 0.0
        try:
            for current in s.ordered:
                bus.update(_checked(current, current.reset(dict(self.config)), t))
            self.rows.append(self.sample(bus))
            first = min(s.period, self.n_ticks)
            for tick in range(first):
                t = tick / s.base
                for current, step in s.table[tick]:
                    bus.update(_checked(current, step(t, bus), t))
                if (tick + 1) % s.record_stride == 0:
                    self.rows.append(self.sample(bus))
        except Exception as exc:
            self._fault(exc, current, t)
        self._check_clock(t)
        return first

    def _stepped(self, first: int) -> None:
        """Every tick: the components due at its phase step, in execution order,
        and the bus is sampled after the ticks the sampling stride asks for."""
        s, bus, sample = self.s, self.bus, self.sample
        base, period, table, chunk = s.base, s.period, s.table, self._chunk()
        update, append = bus.update, self.rows.append
        recorded = [(tick + 1) % s.record_stride == 0 for tick in range(period)]
        current: Component | None = None
        t = first / base
        try:
            for start in range(first, self.n_ticks, chunk):
                for tick in range(start, min(start + chunk, self.n_ticks)):
                    t = tick / base
                    phase = tick % period
                    for current, step in table[phase]:  # noqa: B007
                        out = step(t, bus)
                        if out:
                            update(out)
                    if recorded[phase]:
                        append(sample(bus))
                self._check_clock(t)
        except Exception as exc:
            self._fault(exc, current, t)

    def _skipping(self, planner: Any, first: int) -> None:
        """The single-rate loop, skipping ahead over quiet stretches.

        A stretch ends at a tick where something discrete happens; that tick
        runs as an ordinary one. When no stretch can start, ordinary ticks run
        in bursts that double in length, so that a busy phase (a canopy
        opening, a transient) does not pay for a failed forecast on every tick.
        """
        import numpy as np

        base, bus, due, sample = self.s.base, self.bus, self.s.table[0], self.sample
        names, rows, n_ticks = self.names, self.rows, self.n_ticks
        update, append = bus.update, rows.append
        tick, burst, t = first, 1, first / base
        current: Component | None = None
        planner.begin()
        try:
            while tick < n_ticks:
                current = None
                m, outputs = planner.stretch(tick, n_ticks - tick, bus)
                if m:
                    self._flush()
                    for name, values in outputs.items():
                        bus[name] = float(values[-1])
                    columns = [outputs[name] if name in outputs else np.full(m, bus[name])
                               for name in names]
                    self.chunks.append(np.column_stack(columns) if columns
                                       else np.empty((m, 0)))
                    tick += m
                    burst = 1
                else:
                    burst = min(2 * burst, int(base))
                end = min(tick + (1 if m else burst), n_ticks)
                while tick < end:
                    t = tick / base
                    if planner.idle:
                        for current, step in due:  # noqa: B007
                            out = step(t, bus)
                            if out:
                                update(out)
                    else:
                        planner.tick(t, due, bus)
                    append(sample(bus))
                    tick += 1
                self._check_clock(t)
            planner.finish()
        except Exception as exc:
            self._fault(exc, current or planner.current, t)

    # -- helpers -----------------------------------------------------------------
    def _chunk(self) -> int:
        """Ticks between looks at the wall clock: whole hyper-periods, about a
        simulated second."""
        period = self.s.period
        return period * max(1, -(-int(self.s.base) // period))

    def _check_clock(self, t: float) -> None:
        if self.timeout is not None and _time.perf_counter() - self.started > self.timeout:
            _timed_out(self.fidelity, self.timeout, t, self.seconds, self.config)

    def _fault(self, exc: BaseException, current: Component | None, t: float) -> None:
        """Re-raise a component's exception as a SimulationError naming it."""
        if isinstance(exc, (SimulationError, KeyboardInterrupt)):
            raise exc
        name = current.label if current is not None else "?"
        raise SimulationError(
            f"component {name!r} raised {type(exc).__name__}: {exc} at t={t:.4f} s "
            f"({self.fidelity} run)", component=name, time=t,
            config=dict(self.config)) from exc

    def _flush(self) -> None:
        import numpy as np

        if self.rows:
            rows = self.rows
            self.chunks.append(np.array(rows, dtype=float).reshape(len(rows), len(self.names)))
            rows.clear()

    def _trace(self) -> Trace:
        import numpy as np

        self._flush()
        chunks = self.chunks or [np.empty((0, len(self.names)))]
        table = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
        columns = {s: np.ascontiguousarray(table[:, i]) for i, s in enumerate(self.names)}
        return Trace(period=1.0 / self.s.sample_rate, signals=columns,
                     config=dict(self.config), fidelity=self.fidelity,
                     components=tuple(c.label for c in self.s.ordered),
                     seconds=_time.perf_counter() - self.started)


def _timed_out(fidelity: str, timeout: float, t: float, seconds: float,
               config: Mapping[str, Any]) -> None:
    raise SimulationTimeout(
        f"{fidelity} run exceeded {timeout:g} s of wall time at "
        f"t={t:.3f} s of {seconds:g} s simulated", time=t, config=dict(config))


def _checked(c: Component, out: Mapping[str, float] | None, t: float) -> Mapping[str, float]:
    if not out:
        return {}
    extra = set(out) - set(c.writes)
    if extra:
        raise SimulationError(
            f"component {c.label!r} returned {sorted(extra)}, which it does not declare "
            f"in writes {list(c.writes)}", component=c.label, time=t)
    return out
