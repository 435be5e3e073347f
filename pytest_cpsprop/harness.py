"""One property of one system, prepared to run and judge at either fidelity.

Everything that depends only on the property and the system is worked out
once here: the parsed property and its slice, the property bounded to the
mission, the run length, the compiled oracle, and a schedule per fidelity.
Every stage of a check (replay, search, escalation, conformance, campaign)
runs configurations through one :class:`Harness`, so each of them runs a
configuration the same way, and the surrogate's time is counted in one place.
"""

from __future__ import annotations

import copy
import math
import pickle
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .component import Trace
from .errors import RUN_STATE_ADVICE, CpsError, SimulationError
from .executor import Executor, Later, Outcome
from .modes import ModeMachine
from .oracle import Judgement, Oracle
from .outcomes import Fidelity, RunVerdict
from .schedule import Schedule
from .search import config_key, keep_near
from .skipping import Skipper
from .stl import Property, as_property
from .system import System


@dataclass
class Judged:
    """The judgement of one configuration on one fidelity (``pytest_cpsprop.judge``)."""

    fidelity: Fidelity
    config: dict[str, Any]
    verdict: RunVerdict
    robustness: float
    first_violation_s: float | None
    seconds: float
    trace: Trace | None = None

    @property
    def violated(self) -> bool:
        return self.verdict == RunVerdict.VIOLATED


#: surrogate runs measured in-process before a batch may go to the executor
BATCH_PROBE = 5
#: seconds a surrogate run must take for a batch of them to go to the executor
BATCH_SECONDS = 0.05
#: seconds the runs of a batch known in full (a store's replays) must take in
#: this process for groups of them to pay on the executor (a worker process
#: starts in about a second, and every trace comes back through a pipe)
GROUPS_PAY_SECONDS = 2.0
#: tasks per worker process in a batch of groups: the load stays balanced
#: when some groups run slower than others
GROUPS_PER_WORKER = 4
#: bytes of traces a batch of groups may hold at once (its caller asks again
#: for the rest)
AHEAD_BYTES = 256 * 2**20


class Harness:
    """A property compiled for a system; runs and judges configurations.

    ``full_timeout`` bounds the wall time of one full-model run (the
    scheduler checks it once a simulated second). The surrogate skips ahead
    over quiet stretches where its components opted in (``skipping.py``);
    the full model, the arbiter of every verdict, steps every tick.
    """

    def __init__(self, system: System, prop: str | Property, *, stl_backend: str = "auto",
                 full_timeout: float | None = None, executor: Executor | None = None,
                 horizon: str = "extend") -> None:
        self.system = system
        self.stl_backend = stl_backend
        #: where full runs go: worker processes or a cluster (``executor.py``),
        #: or None: in-process
        self.executor = executor
        #: per fidelity, its runner pickled for the worker processes (or why it
        #: cannot be pickled), made on first use
        self._payloads: dict[str, bytes | Exception] = {}
        self._key = uuid.uuid4().hex
        self.property = as_property(prop)
        self.slice = system.slice(self.property)
        self.judged = self.property.bounded(system.duration)
        self.horizon = horizon
        self.seconds = system.run_length(self.property, horizon)
        self.oracle = Oracle(self.judged, system.period, self.slice.property_params,
                             stl_backend)
        self.full_timeout = full_timeout
        rate = float(system.sample_rate or 0.0)
        # the slice's reduced mode machines are built here, fresh: their
        # state as built joins the System's, put back before every run
        built = {id(c) for c in [*system.components, *system.stand_ins.values()]}
        pristine = system.pristine.adding(
            [c for c in self.slice.components if id(c) not in built])
        self.surrogate = Skipper(Schedule(self.slice.components, rate, pristine))
        self.full = Schedule(system.components, rate, system.pristine)
        self.surrogate_seconds = 0.0   # wall time of every surrogate run judged
        #: surrogate runs made in this process and their simulation seconds:
        #: what decides whether a batch of them pays on the executor
        self._stepped = [0, 0.0]
        #: surrogate runs made ahead on the executor, not asked for yet (key:
        #: config): a trace or a fault (:meth:`prefetch`), or a run under way
        #: (:meth:`prefetch_all`)
        self._ahead: dict[tuple[Any, ...], Trace | SimulationError | _Pending] = {}
        #: set when a worker's run of the surrogate differed from this
        #: process's: no more runs from workers (:meth:`_arrived`)
        self._groups_off = False
        self.full_runs = 0             # full-model runs started, for every purpose
        #: the retained transitions' guards of the slice's mode machines, each a
        #: margin signal computed from a run's trace (``modes.GuardMargin``)
        self.margins = {name: m for c in self.slice.components
                        if isinstance(c, ModeMachine) for name, m in c.margins().items()}
        declared = tuple(g for c in self.slice.components for g in c.guards)
        #: the signals a surrogate run must record for the property and the guards
        self.recorded = tuple(dict.fromkeys(
            [*self.slice.property_signals, *declared,
             *(s for m in self.margins.values() for s in m.signals)]))
        #: the guards the surrogate can see (``Component.guards`` and the mode
        #: machines' margins), on every run
        self.guards = (*declared, *self.margins)
        #: per guard, the satisfying configurations that came closest to it
        self.near_guards: dict[str, list[tuple[float, dict[str, Any]]]] = {
            g: [] for g in self.guards}

    @property
    def backend(self) -> str:
        return self.oracle.backend

    def complete(self, config: Mapping[str, Any]) -> dict[str, Any]:
        """``config`` with the space's defaults filled in, checked against the space."""
        return self.system.space.complete(config)

    def run(self, config: Mapping[str, Any], fidelity: str = Fidelity.SURROGATE, *,
            everything: bool = False) -> Trace:
        """One run of ``config``. A surrogate run records only the property's
        signals unless ``everything`` (artifacts, campaign margins) asks for
        all; a full run records every signal, within ``full_timeout``."""
        config = self.complete(config)
        if fidelity == Fidelity.FULL:
            if self.isolated():
                trace, _ = self.run_full([config])[0]
                if isinstance(trace, SimulationError):
                    raise trace
                return trace
            self.full_runs += 1
            trace = self.full.run(config, seconds=self.seconds, fidelity=Fidelity.FULL,
                                  timeout=self.full_timeout)
        elif fidelity == Fidelity.SURROGATE:
            # the key is worked out only when a batch left runs waiting: a
            # search without batches pays nothing for them on this hot path
            ahead = self._ahead.pop(config_key(config), None) \
                if self._ahead and not everything else None
            if isinstance(ahead, _Pending):
                ahead = self._arrived(config, ahead)   # None: made here after all
            if isinstance(ahead, SimulationError):
                raise ahead
            if ahead is not None:   # made on the executor, margins and all
                return ahead
            return self._surrogate_here(config, None if everything else self.recorded)
        else:
            raise ValueError(f"fidelity must be 'full' or 'surrogate', got {fidelity!r}")
        return self._with_margins(trace)

    def _surrogate_here(self, config: Mapping[str, Any],
                        record: Sequence[str] | None) -> Trace:
        """One surrogate run in this process, its guard margins added; counted
        with its seconds, which decide whether batches pay on the executor."""
        started = time.perf_counter()
        trace = self.surrogate.run(config, seconds=self.seconds,
                                   fidelity=Fidelity.SURROGATE, record=record)
        self._stepped[0] += 1
        self._stepped[1] += time.perf_counter() - started
        return self._with_margins(trace)

    def _with_margins(self, trace: Trace) -> Trace:
        """``trace`` with the mode machines' guard margins computed from it."""
        for name, margin in self.margins.items():
            trace.signals[name] = margin.along(trace)
        return trace

    def judge(self, config: Mapping[str, Any], fidelity: str = Fidelity.SURROGATE
              ) -> Judgement:
        """The oracle's judgement of one run of ``config``."""
        return self.run_judged(config, fidelity)[1]

    def run_judged(self, config: Mapping[str, Any], fidelity: str = Fidelity.SURROGATE, *,
                   everything: bool = False) -> tuple[Trace, Judgement]:
        """One run of ``config`` and its judgement; surrogate time is counted."""
        started = time.perf_counter()
        try:
            trace = self.run(config, fidelity, everything=everything)
            judgement = self.oracle.judge(trace)
            if judgement.first_violation_s is not None:
                judgement.modes = self.modes_at(trace, judgement.first_violation_s)
            if self.guards and fidelity == Fidelity.SURROGATE:
                judgement.guards = closest_margins(trace, self.guards)
                for g, margin in judgement.guards.items():
                    if not judgement.violated and math.isfinite(margin):
                        keep_near(self.near_guards[g], abs(margin), trace.config)
            return trace, judgement
        finally:
            if fidelity == Fidelity.SURROGATE:
                self.surrogate_seconds += time.perf_counter() - started

    def modes_at(self, trace: Trace, seconds: float) -> dict[str, str]:
        """Per mode machine the trace recorded, the name of its mode at ``seconds``."""
        out = {}
        i = round(seconds / trace.period)
        for c in self.system.components:
            if not isinstance(c, ModeMachine):
                continue
            mode = trace.signals.get(c.mode_signal)
            if mode is not None and len(mode):
                code = float(mode[min(i, len(mode) - 1)])
                out[c.label] = c.names.get(code, f"{code:g}")
        return out

    def guard_errors(self, config: Mapping[str, Any],
                     full: Trace) -> tuple[dict[str, float], set[str]]:
        """How far the surrogate's guards are from the full model's on ``config``:
        the largest difference over the samples where both have taken the
        decision (guards neither ever took are left out), and the guards whose
        decision went the other way in the two models (a margin >= 0 in one,
        < 0 in the other, at a sample where both had decided)."""
        if not self.guards:
            return {}, set()
        surrogate = self.run(config)
        errors, flipped = {}, set()
        for g in self.guards:
            a, b = surrogate.signals.get(g), full.signals.get(g)
            error = _largest_difference(a, b)
            if error is not None:
                errors[g] = error
                if _decided_apart(a, b):
                    flipped.add(g)
        return errors, flipped

    def judged_run(self, config: Mapping[str, Any], fidelity: str = Fidelity.SURROGATE, *,
                   keep_trace: bool = False) -> Judged:
        """One run of ``config`` judged, as the public :class:`Judged` record."""
        started = time.perf_counter()
        trace, j = self.run_judged(config, fidelity, everything=keep_trace)
        return Judged(fidelity=Fidelity(fidelity), config=dict(trace.config),
                      verdict=RunVerdict.VIOLATED if j.violated else RunVerdict.SATISFIED,
                      robustness=j.robustness, first_violation_s=j.first_violation_s,
                      seconds=time.perf_counter() - started,
                      trace=trace if keep_trace else None)

    def isolated(self) -> bool:
        """Whether full runs go to the executor's worker processes (their
        deadline, not an alarm in this process, bounds them)."""
        return self.executor is not None and self._shippable()

    def run_full(self, configs: Sequence[Mapping[str, Any]]) -> list[Outcome]:
        """Full runs of ``configs`` on the executor, concurrently where it can,
        each outcome (a trace or the fault) in the order of ``configs``."""
        payload = self._payloads.get(Fidelity.FULL)
        assert self.executor is not None and isinstance(payload, bytes)
        self.full_runs += len(configs)
        outcomes = self.executor.run(self._key, payload,
                                     [self.complete(c) for c in configs], self.full_timeout)
        return [(self._with_margins(t) if isinstance(t, Trace) else t, seconds)
                for t, seconds in outcomes]

    def prefetch(self, configs: Sequence[Mapping[str, Any]]) -> None:
        """Make the surrogate runs of ``configs`` ahead, at once, on the
        executor's worker processes, when that pays (:meth:`_batch_pays`).

        A search that proposes a batch (a CMA-ES generation, a chunk of
        uniform draws) calls this before it asks for the runs one by one; a
        later :meth:`run` of one of them takes its trace, and judging, the
        near-guard records and the counts happen then, in the order the
        search asks, exactly as in a serial search. Runs the search never
        asks for (it stopped at a violation) are dropped unseen: the answers
        are the same with or without a batch, only the wall time differs.
        """
        if len(configs) < 2 or not self._batch_pays():
            return
        todo: dict[tuple[Any, ...], dict[str, Any]] = {}
        for c in configs:
            c = self.complete(c)
            todo.setdefault(config_key(c), c)
        todo = {k: c for k, c in todo.items() if k not in self._ahead}
        payload = self._pickled(Fidelity.SURROGATE)
        if len(todo) < 2 or isinstance(payload, Exception):
            return   # an unpicklable surrogate stays in this process
        assert self.executor is not None
        started = time.perf_counter()
        outcomes = self.executor.run(self._key + "-surrogate", payload,
                                     list(todo.values()), None)
        self.surrogate_seconds += time.perf_counter() - started
        for key, (trace, _) in zip(todo, outcomes, strict=True):
            self._ahead[key] = trace

    def prefetch_all(self, configs: Sequence[Mapping[str, Any]]) -> int:
        """Make ahead, on the executor's worker processes, the surrogate runs
        of the first configurations of ``configs``, every one of which the
        caller will ask for (a store's replays), many runs to a round trip,
        when that pays (:meth:`_groups_pay`); returns how many of ``configs``
        it dealt with (0: none; their runs stay in this process).

        Of N worker processes, each makes about 1/(N+1) of them, and this
        process the first 1/(N+1) meanwhile, as the caller asks for them.

        Only traces are kept: a run that faulted on a worker, or whose worker
        died, is made here when it is asked for, so the caller gets what a
        serial run gives, trace or fault. The first run of every group is
        made here too and must equal the worker's, sample for sample: a
        surrogate whose runs depend on the process (state outside its
        components) is then run here only, and a note says why
        (:meth:`_arrived`). Judging happens when the caller asks, in its
        order, as after :meth:`prefetch`. The traces held at once are bounded
        (``AHEAD_BYTES``): the caller calls again for the rest.
        """
        if self._groups_off or not self._groups_pay(len(configs)):
            return 0
        payload = self._pickled(Fidelity.SURROGATE)
        if isinstance(payload, Exception):
            return 0   # an unpicklable surrogate stays in this process
        assert self.executor is not None
        width = self.executor.width
        window = configs[:max(2 * (width + 1), AHEAD_BYTES // self._trace_bytes())]
        # this process makes its share, the head, while the workers make the rest
        todo: dict[tuple[Any, ...], dict[str, Any]] = {}
        for c in window[len(window) // (width + 1):]:
            c = self.complete(c)
            todo.setdefault(config_key(c), c)
        todo = {k: c for k, c in todo.items() if k not in self._ahead}
        size = max(1, math.ceil(len(todo) / (width * GROUPS_PER_WORKER)))
        later = self.executor.run_grouped(self._key + "-surrogate", payload,
                                          list(todo.values()), None, size)
        for i, (key, wait) in enumerate(zip(todo, later, strict=True)):
            self._ahead[key] = _Pending(wait, check=i % size == 0)
        return len(window)

    def _arrived(self, config: dict[str, Any], pending: _Pending) -> Trace | None:
        """The trace of a run made on a worker (:meth:`prefetch_all`), or None
        where it must be made here: it gave no trace, or the groups were
        stopped. A run to check is made here as well; if the two differ, the
        groups stop (every run from then on is made here) and the run made
        here is the answer."""
        trace = pending.trace()
        if trace is None or self._groups_off or not pending.check:
            return None if self._groups_off else trace
        here = self._surrogate_here(config, self.recorded)
        where = _first_difference(trace, here)
        if where is None:
            return trace
        self._groups_off = True
        i, name = where
        assert self.executor is not None
        self.executor.notes.append(
            f"the surrogate of System {self.system.name!r} was replayed in the pytest "
            f"process only: a run made on a worker process differed from the same run "
            f"made here ({name!r} at t={i * trace.period:.4f} s), so its runs depend on "
            f"the process (state kept outside its components); {RUN_STATE_ADVICE}")
        return here

    def _groups_pay(self, n: int) -> bool:
        """Whether ``n`` surrogate runs should go to the executor in groups: it
        runs groups on local processes that have cores to run on
        (``Executor.shares_replays``: the default single worker, the full
        model's, only where this process has a second core; sharing one core
        with it costs the pipe and gains nothing), and ``n`` runs at the rate
        of those made here so far (at least ``BATCH_PROBE``) would take
        ``GROUPS_PAY_SECONDS`` or more here."""
        runs, seconds = self._stepped
        return (self.executor is not None and self.executor.groups
                and self.executor.shares_replays and runs >= BATCH_PROBE
                and seconds / runs * n >= GROUPS_PAY_SECONDS)

    def _trace_bytes(self) -> int:
        """About the bytes of one surrogate trace: its samples of the signals
        recorded and the guards' margins."""
        samples = math.ceil(self.seconds * float(self.system.sample_rate or 1.0)) + 1
        return max(1, 8 * samples * (len(self.recorded) + len(self.margins)))

    def _batch_pays(self) -> bool:
        """Whether surrogate runs should go to the executor: it runs two or
        more at once, and the runs made here so far (at least
        ``BATCH_PROBE``) took ``BATCH_SECONDS`` or more each, so a worker's
        round trip (milliseconds: the configuration out, the property's
        signals back) is small beside a run."""
        runs, seconds = self._stepped
        return (self.executor is not None and self.executor.width > 1
                and runs >= BATCH_PROBE and seconds / runs >= BATCH_SECONDS)

    def _pickled(self, fidelity: str) -> bytes | Exception:
        """The runner of ``fidelity`` pickled for the worker processes, once,
        or the error that kept it from being pickled."""
        if fidelity not in self._payloads:
            runner = FullRunner(self.system, self.property.text, self.stl_backend,
                                self.full_timeout, self.seconds, fidelity)
            try:
                self._payloads[fidelity] = pickle.dumps(runner)
            except Exception as exc:  # pickling runs the user's __reduce__s: any error
                self._payloads[fidelity] = exc
        return self._payloads[fidelity]

    def _shippable(self) -> bool:
        """Whether the full model can go to the worker (pickled once); if not,
        it runs in-process and the worker's notes say why."""
        payload = self._pickled(Fidelity.FULL)
        if isinstance(payload, Exception):
            assert self.executor is not None
            self.executor.notes.append(
                f"the full model of System {self.system.name!r} ran in-process: it "
                f"cannot be sent to the worker process ({type(payload).__name__}: "
                f"{payload}); define its components at module level, and give a component "
                f"that holds a process-local handle (a simulator client, a socket) a "
                f"__getstate__ that leaves it out, to isolate it")
            self.executor = None
            return False
        return True

    def check_repeatable(self, config: Mapping[str, Any], fidelity: str,
                         first: Trace | None = None, violated: bool = False) -> None:
        """Run ``config`` again (after ``first``, or twice) and require the same
        trace: a verdict must not depend on the runs made before it.

        Every run starts from the state the components were built with
        (``component.Pristine``), so what is left to catch is state kept
        elsewhere: class attributes, module globals, files. A difference is a
        SimulationError naming the first signal that differs, its writer, and
        the components whose attributes ended the two runs differently.
        """
        components = self.full.ordered if fidelity == Fidelity.FULL else \
            self.surrogate.schedule.ordered
        if first is None:
            first = self.run(config, fidelity, everything=True)
            # a search meets each configuration once, so this run is the
            # first to repeat the one that found the violation
            if violated and not self.oracle.judge(first).violated:
                error = CpsError(
                    f"the {fidelity} is not deterministic: a configuration that violated "
                    f"the property satisfies it when run again; {RUN_STATE_ADVICE}")
                error.config = dict(config)   # kept in the store as a crash entry
                raise error
        ends = [_attributes(c) for c in components]
        second = self.run(config, fidelity, everything=True)
        where = _first_difference(first, second)
        if where is None:
            return
        i, name = where
        writer = next((c.label for c in components if name in c.writes), "?")
        changed = [f"{c.label} ({', '.join(keys)})" for c, end in zip(components, ends,
                                                                        strict=True)
                   if (keys := _differing(end, _attributes(c)))]
        raise SimulationError(
            f"the {fidelity} run of this configuration is not repeatable: {name!r} "
            f"(written by {writer!r}) is {float(first.signals[name][i])!r} in one run and "
            f"{float(second.signals[name][i])!r} in the next, at t={i * first.period:.4f} s; "
            f"{RUN_STATE_ADVICE}"
            + (f"; attributes that ended the two runs differently: {'; '.join(changed)}"
               if changed else ""), config=dict(config))

    def verify_skipping(self, config: Mapping[str, Any] | None) -> None:
        """Check that the skipping surrogate reproduces a stepped run of
        ``config``; a difference is a SimulationError naming the component."""
        if config is None:
            return
        problem = self.surrogate.verify(self.complete(config), self.seconds,
                                        Fidelity.SURROGATE)
        if problem is not None:
            raise SimulationError(problem, config=dict(config))


class _Pending:
    """A surrogate run under way on the executor (:meth:`Harness.prefetch_all`);
    ``check``: made here as well when it arrives, and compared."""

    def __init__(self, wait: Later, check: bool = False) -> None:
        self.wait, self.check = wait, check

    def trace(self) -> Trace | None:
        """Its trace once made, or None where it gave none (a fault, a death,
        any failure of the executor): the caller then makes the run itself,
        so that what it sees is what a serial run gives."""
        try:
            outcome, _ = self.wait()
        except Exception:
            return None
        return outcome if isinstance(outcome, Trace) else None


class FullRunner:
    """What the worker process runs: the full model of one harness, built there
    (or its surrogate, for the batches of :meth:`Harness.prefetch`).

    Pickled by reference to this class, so the worker imports the plugin (and
    the user's component modules) through pickle, once per System.
    """

    def __init__(self, system: System, formula: str, backend: str,
                 timeout: float | None, seconds: float,
                 fidelity: str = Fidelity.FULL) -> None:
        self.system, self.formula, self.backend = system, formula, backend
        self.timeout, self.seconds, self.fidelity = timeout, seconds, fidelity
        self._harness: Harness | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {**vars(self), "_harness": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        # built as it arrives in the worker, so that compiling the property
        # counts against the worker's start-up, not against a run's budget
        vars(self).update(state)
        self._harness = Harness(self.system, self.formula, stl_backend=self.backend,
                                full_timeout=self.timeout)
        self._harness.seconds = self.seconds

    def __call__(self, config: Mapping[str, Any]) -> Trace:
        assert self._harness is not None
        return self._harness.run(config, self.fidelity)


def closest_margins(trace: Trace, names: tuple[str, ...]) -> dict[str, float]:
    """Each guard's margin where the run came closest to its decision
    (signed: which side it was on), or inf when it never took the decision."""
    import numpy as np

    out = {}
    for g in names:
        values = trace.signals[g] if g in trace.signals else np.empty(0)
        finite = values[np.isfinite(values)]
        out[g] = float(finite[np.abs(finite).argmin()]) if len(finite) else math.inf
    return out


def proximity(trace: Trace, names: tuple[str, ...]) -> dict[str, float]:
    """How close a run came to each guard: the smallest |margin| it recorded."""
    return {g: abs(m) for g, m in closest_margins(trace, names).items()}


def _largest_difference(a: Any, b: Any) -> float | None:
    import numpy as np

    if a is None or b is None:
        return None
    n = min(len(a), len(b))
    both = np.isfinite(a[:n]) & np.isfinite(b[:n])
    if not both.any():
        return None
    return float(np.abs(a[:n][both] - b[:n][both]).max())


def _decided_apart(a: Any, b: Any) -> bool:
    """Whether two recordings of a guard took its decision on opposite sides."""
    import numpy as np

    n = min(len(a), len(b))
    both = np.isfinite(a[:n]) & np.isfinite(b[:n])
    return bool(((a[:n][both] >= 0.0) != (b[:n][both] >= 0.0)).any())


def _first_difference(a: Trace, b: Trace) -> tuple[int, str] | None:
    """The first sample and signal at which two traces differ, if any."""
    import numpy as np

    first: tuple[int, str] | None = None
    for name, x in a.signals.items():
        y = b.signals.get(name)
        if y is None or len(y) != len(x):
            return 0, name
        bad = np.flatnonzero(~((x == y) | (np.isnan(x) & np.isnan(y))))
        if len(bad) and (first is None or bad[0] < first[0]):
            first = (int(bad[0]), name)
    return first


def _attributes(c: Any) -> dict[str, Any]:
    """A component's attributes, copied where they can be (to compare later)."""
    out = {}
    for key, value in vars(c).items():
        try:
            out[key] = copy.deepcopy(value)
        except Exception:  # an uncopyable attribute (a handle) cannot be compared
            continue
    return out


def _differing(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Names of the attributes that differ between two snapshots."""
    import numpy as np

    names = []
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            names.append(key)
            continue
        try:
            same = bool(np.array_equal(a[key], b[key])) if isinstance(a[key], np.ndarray) \
                else bool(a[key] == b[key])
        except Exception:  # no meaningful equality: not reported
            same = True
        if not same:
            names.append(key)
    return names
