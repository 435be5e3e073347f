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
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Mapping, NamedTuple, Sequence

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
        """Commit the longest quiet stretch of at most ``n`` ticks from ``start``.

        Returns its length ``m`` (0 when the next tick is not quiet) and the
        flowing components' outputs over it.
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
        commits = []
        for c in self.flows:
            self.current = c
            forecast = c.forecast(t, self._inputs(c, len(t), bus, outputs))
            if forecast is None:
                return 0, {}
            _check_forecast(c, forecast, len(t))
            outputs.update(forecast.outputs)
            commits.append(forecast.commit)
        for c in self.late:
            m = min(m, self._quiet(c, t, bus, outputs))
            if m <= 0:
                return 0, {}
        for c, commit in zip(self.flows, commits):
            self.current = c
            commit(m)
        self.current = None
        return m, {s: a[:m] for s, a in outputs.items()}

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
