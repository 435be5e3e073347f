"""Skipping ahead: run the stretches in which nothing discrete happens at once.

A surrogate at 48 Hz spends its minute of simulated time calling components
that, on nearly every tick, do nothing worth a Python call: a controller
compares the battery with a threshold and returns None, a latch stays
latched, a reduced plant integrates along a path it could compute in one go.
Calling each of them on each tick costs microseconds the interpreter cannot
make cheaper, and it is the whole cost of a surrogate run.

Two optional :class:`~pytest_cpsprop.system.Component` methods let the
scheduler step over such stretches exactly instead:

``forecast(t, inputs)`` (a *flowing* component: a plant, an integrator)
    the outputs of the next ``len(t)`` steps in one call, given the inputs
    each step would see, plus a ``commit(m)`` that moves the component to its
    state after the first ``m`` of them;
``quiet(t, inputs)`` (a *discrete* component: a mode machine, a latch)
    how many of the next steps would write nothing and change no state.

A stretch holds the discrete components' outputs: the flowing components
forecast under that assumption, then each discrete component says how long
it stays quiet on the forecast inputs, and the stretch is cut there. The
tick at which something discrete happens runs as an ordinary tick, every
component stepped, so events keep the scheduler's own semantics. Nothing is
approximated here: a run that skips ahead records the same trace as one that
steps every tick, provided each component's ``forecast`` and ``quiet`` agree
with its ``step`` (``tests/test_skipping.py`` checks the example's against
their ``step``; ``run(..., skip_ahead=False)`` is the reference).

Only single-rate runs sampled every tick skip ahead, and only when every
component offers one of the two methods; anything else is stepped as before.
Only surrogate runs skip by default: the full model, the arbiter of every
verdict, steps every tick. ``verify`` runs a configuration both ways; the
plugin calls it on the configuration that decides each test's verdict.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Mapping, NamedTuple, Sequence

from .errors import SimulationError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from .system import Component


class Forecast(NamedTuple):
    """What a flowing component returns from ``forecast``.

    ``outputs`` maps every signal the component writes to an array of one
    value per step (the value after that step); ``commit(m)`` applies the
    first ``m`` steps to the component's state. Until ``commit`` is called the
    component must be unchanged: the scheduler may throw a forecast away.
    """

    outputs: Mapping[str, "np.ndarray"]
    commit: Callable[[int], None]


def offers(c: "Component", method: str) -> bool:
    """Whether ``c``'s class overrides the Component method ``method``."""
    from .system import Component

    return getattr(type(c), method) is not getattr(Component, method)


class Planner:
    """Cuts a run into stretches; built once per run by :meth:`for_run`.

    For each reader and each signal it reads, the planner knows whether the
    reader sees the writer's value of the same tick (the writer steps before
    it) or of the tick before (after it, or itself): the same rule the
    ordinary tick follows, so a forecast input is the writer's forecast,
    shifted by one tick where the reader would see the previous value.
    """

    def __init__(self, ordered: Sequence["Component"], base: float,
                 flows: list["Component"], events: list["Component"]) -> None:
        self.base = base
        self.flows = flows
        self.current: "Component | None" = None   # the component being asked, for errors
        self.live: dict["Component", _Live] = {}   # forecasts not yet committed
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
    def for_run(cls, ordered: Sequence["Component"], base: float) -> "Planner | None":
        """A planner, or None when some component offers neither method or the
        flowing components feed each other in a cycle."""
        flows = [c for c in ordered if offers(c, "forecast")]
        events = [c for c in ordered if c not in flows and offers(c, "quiet")]
        if len(flows) + len(events) < len(ordered):
            return None
        order = _flow_order(flows)
        if order is None:
            return None
        return cls(ordered, base, order, events)

    def stretch(self, start: int, n: int, bus: Mapping[str, float]
                ) -> tuple[int, dict[str, "np.ndarray"]]:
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
        for c in self.early:
            m = min(m, self._quiet(c, t, bus, outputs))
            if m <= 0:
                return 0, {}
        t = t[:m]   # the flows need not look past a cut already known
        fresh = {}
        forecast_all = True
        for c in self.flows:
            self.current = c
            inputs = self._inputs(c, len(t), bus, outputs)
            live = self.live.get(c)
            if live is not None and live.covers(inputs, len(t)):
                outputs.update(live.ahead(len(t)))
                continue
            self._drop(c)
            forecast = c.forecast(t, inputs)
            if forecast is None:
                forecast_all = False
                break
            _check_forecast(c, forecast, len(t))
            fresh[c] = _Live(forecast, inputs)
            outputs.update(forecast.outputs)
        for c in self.late if forecast_all else ():
            m = min(m, self._quiet(c, t, bus, outputs))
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

    def tick(self, t: float, due: Sequence[tuple["Component", Any]],
             bus: dict[str, float]) -> None:
        """An ordinary tick, in which a flowing component with a live forecast
        takes its next forecast values instead of stepping, as long as the
        inputs it reads are those the forecast assumed."""
        update = bus.update
        for c, step in due:
            self.current = c
            live = self.live.get(c)
            if live is not None:
                if live.expects(bus):
                    update(live.next())
                    continue
                self._drop(c)
            out = step(t, bus)
            if out:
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

    def _drop(self, c: "Component") -> None:
        live = self.live.pop(c, None)
        if live is not None and live.offset:
            live.forecast.commit(live.offset)

    def _quiet(self, c: "Component", t: "np.ndarray", bus: Mapping[str, float],
               outputs: Mapping[str, "np.ndarray"]) -> int:
        self.current = c
        q = c.quiet(t, self._inputs(c, len(t), bus, outputs))
        try:
            return int(q)
        except (TypeError, ValueError):
            raise SimulationError(f"component {c.label!r}: quiet() must return a number "
                                  f"of steps, got {q!r}", component=c.label) from None

    def _inputs(self, c: "Component", n: int, bus: Mapping[str, float],
                outputs: Mapping[str, "np.ndarray"]) -> dict[str, "np.ndarray"]:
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

    __slots__ = ("forecast", "inputs", "offset", "length")

    def __init__(self, forecast: Forecast, inputs: Mapping[str, "np.ndarray"]) -> None:
        self.forecast = forecast
        self.inputs = inputs
        self.offset = 0
        self.length = len(next(iter(forecast.outputs.values())))

    def covers(self, inputs: Mapping[str, "np.ndarray"], n: int) -> bool:
        """Whether the next ``n`` steps are forecast, for these very inputs."""
        import numpy as np

        i = self.offset
        if i + n > self.length:
            return False
        return all(np.array_equal(a, self.inputs[s][i:i + n]) for s, a in inputs.items())

    def ahead(self, n: int) -> dict[str, "np.ndarray"]:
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


def verify(schedule: Any, config: Mapping[str, Any], seconds: float, fidelity: str) -> str | None:
    """Run ``config`` skipping ahead and stepped; say where they part, if they do.

    Returns None when the schedule does not skip or the two traces agree (to
    ``RTOL``/``ATOL``), else a message naming the first signal that differs,
    when, and the component that writes it.
    """
    import numpy as np

    if schedule.planner is None:
        return None
    skipped = schedule.run(config, seconds=seconds, fidelity=fidelity, skip_ahead=True)
    stepped = schedule.run(config, seconds=seconds, fidelity=fidelity, skip_ahead=False)
    first: tuple[int, str] | None = None
    for name, a in skipped.signals.items():
        b = stepped.signals[name]
        bad = np.flatnonzero(~np.isclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True))
        if len(bad) and (first is None or bad[0] < first[0]):
            first = (int(bad[0]), name)
    if first is None:
        return None
    i, name = first
    writer = next(c.label for c in schedule.ordered if name in c.writes)
    return (f"skipping ahead changed the {fidelity} run: {name!r} (written by {writer!r}) "
            f"is {float(skipped.signals[name][i])!r} where stepping every tick gives "
            f"{float(stepped.signals[name][i])!r}, at t={i * skipped.period:.4f} s; the forecast() "
            f"or quiet() of {writer!r} or of a component it reads does not agree with "
            f"its step()")


def _flow_order(flows: list["Component"]) -> list["Component"] | None:
    """Flowing components ordered so that each comes after those it reads."""
    writer = {s: c for c in flows for s in c.writes}
    deps = {c: {writer[s] for s in c.reads if s in writer and writer[s] is not c}
            for c in flows}
    order: list["Component"] = []
    while deps:
        ready = [c for c in flows if c in deps and not deps[c] - set(order)]
        if not ready:
            return None
        for c in ready:
            order.append(c)
            del deps[c]
    return order


def _check_forecast(c: "Component", forecast: Forecast, n: int) -> None:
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
