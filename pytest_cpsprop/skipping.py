"""Skipping ahead: run the stretches in which nothing discrete happens at once.

A surrogate at 48 Hz spends its minute of simulated time calling components
that, on nearly every tick, do nothing worth a Python call: a controller
compares the battery with a threshold and returns None, a latch stays
latched, a reduced plant integrates along a path it could compute in one go.
Calling each of them on each tick costs microseconds the interpreter cannot
make cheaper, and it is the whole cost of a surrogate run.

A component opts in by deriving from one of two classes here, and the
scheduler then steps over such stretches exactly instead:

:class:`Flowing` ``.forecast(t, inputs)`` (a plant, an integrator)
    the outputs of the next ``len(t)`` steps in one call, given the inputs
    each step would see, plus a ``commit(m)`` that moves the component to its
    state after the first ``m`` of them;
:class:`Discrete` ``.quiet(t, inputs)`` (a mode machine, a latch)
    how many of the next steps would write nothing and change no state.

A stretch holds the discrete components' outputs: the flowing components
forecast under that assumption, then each discrete component says how long
it stays quiet on the forecast inputs, and the stretch is cut there. The
tick at which something discrete happens runs as an ordinary tick, every
component stepped, so events keep the scheduler's own semantics. Nothing is
approximated here: a run that skips ahead records the same trace as one that
steps every tick, provided each component's ``forecast`` and ``quiet`` agree
with its ``step`` (``tests/test_skipping.py`` checks the example's against
their ``step``; the plain :class:`~pytest_cpsprop.schedule.Schedule` run is the
reference).

The core scheduler (``schedule.py``) knows nothing of this: :class:`Skipper`
wraps a Schedule and runs it skipping ahead where it can. Only single-rate
runs sampled every tick skip ahead, and only when every component opted in;
anything else is stepped as before. Only surrogate runs skip: the full model,
the arbiter of every verdict, steps every tick. :meth:`Skipper.verify` runs a
configuration both ways; the plugin calls it on the configuration that
decides each test's verdict and on every configuration it runs on the full
model (counterexamples, near misses, conformance pairs, ``decide``).
"""

from __future__ import annotations

import copy
import functools
import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

from .component import Component, Trace
from .errors import SimulationError
from .schedule import Due, Run, Schedule, checked

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np


class Forecast(NamedTuple):
    """What a flowing component returns from ``forecast``.

    ``outputs`` maps every signal the component writes to an array of one
    value per step (the value after that step); ``commit(m)`` applies the
    first ``m`` steps to the component's state. Until ``commit`` is called the
    component must be unchanged: the scheduler may throw a forecast away.
    """

    outputs: Mapping[str, np.ndarray]
    commit: Callable[[int], None]


class Flowing(Component):
    """A component whose steps can be forecast: a plant, an integrator."""

    def forecast(self, t: np.ndarray, inputs: Mapping[str, np.ndarray]
                 ) -> Forecast | None:
        """The outputs of the next ``len(t)`` steps at once, without changing state.

        ``t`` holds the step times and ``inputs`` one value per step of each
        signal in ``reads``. Return a :class:`Forecast` (every signal in
        ``writes`` as an array, and a ``commit(m)`` that applies the first
        ``m`` steps), or None to be stepped instead. It must agree with
        :meth:`step`.
        """
        return None


class Discrete(Component):
    """A component that idles on most ticks: a mode machine, a latch, a monitor."""

    def quiet(self, t: np.ndarray, inputs: Mapping[str, np.ndarray]) -> int:
        """How many of the next ``len(t)`` steps would write nothing and change
        no state, given one value per step of each signal in ``reads``.

        It must agree with :meth:`step`; when in doubt, return fewer steps
        (0 is always right: the tick is then stepped). :func:`probe` answers
        it exactly by running :meth:`step` itself on a copy.
        """
        return 0


def probe(c: Component, t: np.ndarray, inputs: Mapping[str, np.ndarray]) -> int:
    """The steps of ``c`` that write nothing and change no state, found by
    stepping a deep copy of ``c`` on the inputs ahead.

    Exact by construction (it is ``step``, as written) as long as ``step``
    depends only on its time, the signals it reads and the component's own
    attributes; it costs one step of ``c`` alone per tick, where an
    ordinary tick steps every component.
    """
    shadow = copy.deepcopy(c)
    state = vars(shadow)          # the copy's own attributes, compared after every step
    before = copy.deepcopy(state)
    step, names, n = shadow.step, list(inputs), len(t)
    # the inputs are turned into Python numbers a block at a time, doubling:
    # most probes end within a few steps, some run to the end of the stretch
    done, block, repeat = 0, 8, itertools.repeat
    while done < n:
        end = min(n, done + block)
        columns = [inputs[s][done:end].tolist() for s in names]
        rows = zip(*columns, strict=True) if columns else repeat(())  # reads nothing
        # a fresh bus per step, made by map at C speed (a fifth of a probed
        # tick); each row has one value per name, the zip above is strict
        buses = map(dict, map(zip, repeat(names), rows))
        for i, (ti, bus) in enumerate(zip(t[done:end].tolist(), buses, strict=False), done):
            if step(ti, bus) or state != before:
                return i
        done, block = end, 2 * block
    return n


class Planner:
    """Cuts a run into stretches; built once per run by :meth:`for_run`.

    For each reader and each signal it reads, the planner knows whether the
    reader sees the writer's value of the same tick (the writer steps before
    it) or of the tick before (after it, or itself): the same rule the
    ordinary tick follows, so a forecast input is the writer's forecast,
    shifted by one tick where the reader would see the previous value.
    """

    def __init__(self, ordered: Sequence[Component], base: float,
                 flows: list[Flowing], events: list[Discrete]) -> None:
        self.base = base
        self.flows = flows
        self.current: Component | None = None   # the component being asked, for errors
        self.live: dict[Component, _Live] = {}   # forecasts not yet committed
        position = {c: i for i, c in enumerate(ordered)}
        writer = {s: c for c in ordered for s in c.writes}
        flowing = set(flows)
        # (signal, written by a flowing component, seen one tick late)
        self.wiring = {c: [(s, writer.get(s) in flowing,
                            writer.get(s) is not None and position[writer[s]] >= position[c])
                           for s in c.reads] for c in ordered}
        # discrete components that read only held values are asked first: one
        # of them busy (a canopy opening, say) ends the stretch before any
        # forecast is made
        self.early = [c for c in events if not any(f for _, f, _ in self.wiring[c])]
        self.late = [c for c in events if c not in self.early]

    @classmethod
    def for_run(cls, ordered: Sequence[Component], base: float) -> Planner | None:
        """A planner, or None when some component offers neither method or the
        flowing components feed each other in a cycle."""
        flows = [c for c in ordered if isinstance(c, Flowing)]
        events = [c for c in ordered if isinstance(c, Discrete) and not isinstance(c, Flowing)]
        if len(flows) + len(events) < len(ordered):
            return None
        order = _flow_order(flows)
        if order is None:
            return None
        return cls(ordered, base, order, events)

    def stretch(self, start: int, n: int, bus: Mapping[str, float]
                ) -> tuple[int, dict[str, np.ndarray]]:
        """The longest quiet stretch of at most ``n`` ticks from ``start``.

        Returns its length ``m`` (0 when the next tick is not quiet) and the
        flowing components' outputs over it. Their forecasts stay live past
        the stretch (see :meth:`tick`); a component's state is brought up to
        date when its forecast is dropped, or by :meth:`finish`.
        """
        import numpy as np

        t = np.arange(start, start + n) / self.base
        outputs: dict[str, np.ndarray] = {}
        m = n
        for d in self.early:
            m = min(m, self._quiet(d, t, bus, outputs))
            if m <= 0:
                return 0, {}
        t = t[:m]   # the flows need not look past a cut already known
        fresh: dict[Component, _Live] = {}
        forecast_all = True
        for f in self.flows:
            self.current = f
            inputs = self._inputs(f, len(t), bus, outputs)
            live = self.live.get(f)
            if live is not None and live.covers(inputs, len(t)):
                outputs.update(live.ahead(len(t)))
                continue
            self._drop(f)
            forecast = f.forecast(t, inputs)
            if forecast is None:
                forecast_all = False
                break
            _check_forecast(f, forecast, len(t))
            fresh[f] = _Live(forecast, inputs)
            outputs.update(forecast.outputs)
        for d in self.late if forecast_all else ():
            m = min(m, self._quiet(d, t, bus, outputs))
            if m <= 0:
                break
        # forecasts made hold even when no stretch starts: the ordinary ticks
        # take their values, and a later stretch goes on with them
        self.live.update(fresh)
        self.current = None
        if not forecast_all or m <= 0:
            return 0, {}
        for live in self.live.values():
            live.offset += m
        return m, {s: a[:m] for s, a in outputs.items()}

    def tick(self, t: float, due: Sequence[Due],
             bus: dict[str, float]) -> None:
        """An ordinary tick, in which a flowing component with a live forecast
        takes its next forecast values instead of stepping, as long as the
        inputs it reads are those the forecast assumed."""
        update = bus.update
        for c, step, fits in due:
            self.current = c
            live = self.live.get(c)
            if live is not None:
                if live.expects(bus):
                    update(live.next())
                    continue
                self._drop(c)
            out = step(t, bus)
            if out:
                if not fits(out):
                    checked(c, out, t)
                update(out)
        self.current = None

    def begin(self) -> None:
        """Forget the forecasts of an earlier run: each run starts afresh."""
        self.live.clear()
        self.current = None

    @property
    def idle(self) -> bool:
        """No forecast is live: ordinary ticks need not go through :meth:`tick`."""
        return not self.live

    def finish(self) -> None:
        """Apply what the live forecasts used; call at the end of a run."""
        for c in list(self.live):
            self.current = c
            self._drop(c)
        self.current = None

    def _drop(self, c: Component) -> None:
        live = self.live.pop(c, None)
        if live is not None and live.offset:
            live.forecast.commit(live.offset)

    def _quiet(self, c: Discrete, t: np.ndarray, bus: Mapping[str, float],
               outputs: Mapping[str, np.ndarray]) -> int:
        self.current = c
        q = c.quiet(t, self._inputs(c, len(t), bus, outputs))
        try:
            return int(q)
        except (TypeError, ValueError):
            raise SimulationError(f"component {c.label!r}: quiet() must return a number "
                                  f"of steps, got {q!r}", component=c.label) from None

    def _inputs(self, c: Component, n: int, bus: Mapping[str, float],
                outputs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        import numpy as np

        inputs = {}
        for s, flowing, late in self.wiring[c]:
            if not flowing:
                inputs[s] = np.full(n, bus[s])
            elif late:
                shifted = np.empty(n)
                shifted[0] = bus[s]
                shifted[1:] = outputs[s][:-1]
                inputs[s] = shifted
            else:
                inputs[s] = outputs[s]
        return inputs


class _Live:
    """A forecast in use: what it assumed, and how far the run has taken it."""

    __slots__ = ("forecast", "inputs", "length", "offset")

    def __init__(self, forecast: Forecast, inputs: Mapping[str, np.ndarray]) -> None:
        self.forecast = forecast
        self.inputs = inputs
        self.offset = 0
        self.length = len(next(iter(forecast.outputs.values())))

    def covers(self, inputs: Mapping[str, np.ndarray], n: int) -> bool:
        """Whether the next ``n`` steps are forecast, for these very inputs."""
        import numpy as np

        i = self.offset
        if i + n > self.length:
            return False
        return all(np.array_equal(a, self.inputs[s][i:i + n]) for s, a in inputs.items())

    def ahead(self, n: int) -> dict[str, np.ndarray]:
        i = self.offset
        return {s: a[i:i + n] for s, a in self.forecast.outputs.items()}

    def expects(self, bus: Mapping[str, float]) -> bool:
        """Whether the next step is forecast and the bus holds its inputs."""
        i = self.offset
        return i < self.length and all(bus[s] == a[i] for s, a in self.inputs.items())

    def next(self) -> dict[str, float]:
        """The next step's outputs, taken."""
        i = self.offset
        self.offset = i + 1
        return {s: float(a[i]) for s, a in self.forecast.outputs.items()}


#: how closely a skipping run must reproduce the stepped one: forecasts may
#: sum in another order than the steps, not compute something else
RTOL, ATOL = 1e-9, 1e-12


class Skipper:
    """A Schedule that skips ahead over quiet stretches where it can.

    :meth:`run` has the Schedule's signature; it steps every tick when this
    schedule cannot skip (several rates, a sample less often than every tick,
    or a component that did not opt in).
    """

    def __init__(self, schedule: Schedule) -> None:
        self.schedule = schedule

    @functools.cached_property
    def planner(self) -> Planner | None:
        """The skipping plan, or None when this schedule cannot skip ahead."""
        s = self.schedule
        return Planner.for_run(s.ordered, s.base) if s.period == 1 else None

    def run(self, config: Mapping[str, Any], *, seconds: float, fidelity: str,
            timeout: float | None = None, record: Sequence[str] | None = None) -> Trace:
        if self.planner is None:
            return self.schedule.run(config, seconds=seconds, fidelity=fidelity,
                                     timeout=timeout, record=record)
        return SkippingRun(self.schedule, config, seconds, fidelity, timeout, record,
                           self.planner).go()

    def verify(self, config: Mapping[str, Any], seconds: float, fidelity: str) -> str | None:
        """Run ``config`` skipping ahead and stepped; say where they part, if they do.

        Returns None when the schedule does not skip or the two traces agree
        (to ``RTOL``/``ATOL``), else a message naming the first signal that
        differs, when, and the component that writes it.
        """
        import numpy as np

        if self.planner is None:
            return None
        skipped = self.run(config, seconds=seconds, fidelity=fidelity)
        stepped = self.schedule.run(config, seconds=seconds, fidelity=fidelity)
        first: tuple[int, str] | None = None
        for name, a in skipped.signals.items():
            b = stepped.signals[name]
            bad = np.flatnonzero(~np.isclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True))
            if len(bad) and (first is None or bad[0] < first[0]):
                first = (int(bad[0]), name)
        if first is None:
            return None
        i, name = first
        writer = next(c.label for c in self.schedule.ordered if name in c.writes)
        return (f"skipping ahead changed the {fidelity} run: {name!r} (written by "
                f"{writer!r}) is {float(skipped.signals[name][i])!r} where stepping every "
                f"tick gives {float(stepped.signals[name][i])!r}, at "
                f"t={i * skipped.period:.4f} s; the forecast() or quiet() of {writer!r} or "
                f"of a component it reads does not agree with its step()")


class SkippingRun(Run):
    """A single-rate run that steps over quiet stretches at once.

    A stretch ends at a tick where something discrete happens; that tick
    runs as an ordinary one. When no stretch can start, ordinary ticks run in
    bursts that double in length, so that a busy phase (a canopy opening, a
    transient) does not pay for a failed forecast on every tick.
    """

    def __init__(self, schedule: Schedule, config: Mapping[str, Any], seconds: float,
                 fidelity: str, timeout: float | None, record: Sequence[str] | None,
                 planner: Planner) -> None:
        super().__init__(schedule, config, seconds, fidelity, timeout, record)
        self.planner = planner

    def loop(self, first: int) -> None:
        import numpy as np

        planner = self.planner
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
                    self.flush()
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
                        for current, step, fits in due:
                            out = step(t, bus)
                            if out:
                                if not fits(out):
                                    checked(current, out, t)
                                update(out)
                    else:
                        planner.tick(t, due, bus)
                    append(sample(bus))
                    tick += 1
                self.check_clock(t)
            planner.finish()
        except Exception as exc:
            self.fault(exc, current or planner.current, t)


def _flow_order(flows: list[Flowing]) -> list[Flowing] | None:
    """Flowing components ordered so that each comes after those it reads."""
    writer = {s: c for c in flows for s in c.writes}
    deps = {c: {writer[s] for s in c.reads if s in writer and writer[s] is not c}
            for c in flows}
    order: list[Flowing] = []
    while deps:
        ready = [c for c in flows if c in deps and not deps[c] - set(order)]
        if not ready:
            return None
        for c in ready:
            order.append(c)
            del deps[c]
    return order


def _check_forecast(c: Component, forecast: Forecast, n: int) -> None:
    if not isinstance(forecast, Forecast):
        raise SimulationError(f"component {c.label!r}: forecast() must return a Forecast "
                              f"or None, got {type(forecast).__name__}", component=c.label)
    outputs = forecast.outputs
    if set(outputs) != set(c.writes):
        raise SimulationError(
            f"component {c.label!r}: forecast() gave {sorted(outputs)}, but the "
            f"component writes {sorted(c.writes)}", component=c.label)
    for s, a in outputs.items():
        if len(a) != n:
            raise SimulationError(
                f"component {c.label!r}: forecast() gave {len(a)} values of {s!r} "
                f"for {n} steps", component=c.label)
