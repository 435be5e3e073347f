"""Where independent full-model runs go: one interface, local processes or a Dask cluster.

A nightly run asks the full model about many configurations whose runs do
not depend on one another: a conformance sample, the near misses and
near-guard runs of the transference stage, every distinct violation of a
campaign. An :class:`Executor` takes such a batch and gives back one outcome
per configuration, in submission order, whatever order the runs finished
in; the stages then fold the outcomes in that order, exactly as a serial run
would, so a verdict never depends on where or when a run ran.

Three executors share the interface:

- ``LocalWorkers(1)``, the default: one isolated worker process
  (``worker.FullWorker``), runs one after the other, in the calling thread.
- ``LocalWorkers(n)``: n such processes, each fed by a thread of this
  process (the threads only wait on pipes).

At every scale a run whose process dies is retried once (on another process,
or on the fresh one that replaces it with one worker), then it is a fault
that names both deaths: a death that happens only sometimes gets the same
answer on one worker as on many.
- ``DaskCluster(address)``: the workers of an existing Dask distributed
  scheduler; ``distributed`` is the optional extra ``[dask]``, imported
  only here, only when ``--cps-cluster`` asks for it.

The System reaches every worker pickled (``harness.FullRunner``), once per
worker; a System that cannot be pickled never reaches an executor (the
harness runs it in-process and says so).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

from .component import Trace
from .errors import SimulationError, SimulationTimeout
from .worker import START_TIMEOUT, FullWorker, WorkerDied, decode_error, encode_error

#: one full run's outcome: its trace, or the fault that stopped it (as data)
Outcome = tuple["Trace | SimulationError", float]   # and its wall seconds

#: a call that waits for one run's outcome (``Executor.run_grouped``)
Later = Callable[[], Outcome]

#: (completed, running, queued) runs of the batch in progress
ProgressFn = Callable[[int, int, int], None]

#: seconds to wait for a Dask scheduler at start-up before it is a usage error
CONNECT_TIMEOUT = 10.0

#: seconds a lost scheduler connection may take to come back before the runs
#: still out are faults (the session never waits on a dead scheduler)
LOST_GRACE = 10.0

#: seconds between two looks at a batch in progress (progress, the deadline)
POLL = 0.25


def hard_limit(timeout: float | None) -> float | None:
    """The wait for one run: the run's own budget, with the worker's margin."""
    return None if timeout is None else timeout * 1.1 + 1.0


class Executor:
    """Runs batches of full runs; the outcomes come back in submission order."""

    #: how many runs it can make at once (a stage batches this many when it
    #: cannot know whether it will need more)
    width = 1
    #: whether :meth:`run_grouped` sends a group of runs as one task
    groups = False
    #: whether the pytest process may share a store's replay with it: its
    #: processes have cores of their own to run on (``LocalWorkers``)
    shares_replays = False

    def __init__(self) -> None:
        self.notes: list[str] = []
        self.progress: ProgressFn | None = None

    def run(self, key: str, payload: bytes, configs: list[dict[str, Any]],
            timeout: float | None) -> list[Outcome]:
        """One outcome per configuration of ``configs``, in their order;
        ``payload`` is the pickled ``harness.FullRunner`` known as ``key``."""
        raise NotImplementedError

    def run_grouped(self, key: str, payload: bytes, configs: list[dict[str, Any]],
                    timeout: float | None, size: int) -> list[Later]:
        """Start the runs of ``configs``, ``size`` to a task where the executor
        :attr:`groups` (else one a task), for runs shorter than a round trip;
        returns, per configuration in order, a call that waits for its
        outcome, so that the caller can use the first while others still run.

        A death or deadline of a task is the outcome of each of its runs, not
        retried: the caller (``Harness.prefetch_all``) makes such runs itself.
        """
        return [_done(o) for o in self.run(key, payload, configs, timeout)]

    def close(self) -> None:
        """Stop whatever processes or connections it holds."""

    def _report(self, done: int, running: int, queued: int) -> None:
        if self.progress is not None and done + running + queued > 1:   # a batch
            self.progress(done, running, queued)


class LocalWorkers(Executor):
    """``n`` isolated worker processes on this machine."""

    groups = True

    def __init__(self, n: int = 1, cores: int | None = None) -> None:
        super().__init__()
        self.width = n
        #: the cores this pytest process may count on (``session_cores``)
        self.cores = session_cores() if cores is None else cores
        # one worker may use every core; n side by side share them
        self.threads = None if n == 1 else max(1, self.cores // n)
        # the default single worker is the full model's, idle during a replay:
        # a replay is shared with it only where a core is free for it; several
        # workers were asked for, so they are used even on fewer cores
        self.shares_replays = n > 1 or self.cores >= 2
        self._workers = [FullWorker(self.threads) for _ in range(n)]
        self._idle = list(self._workers)
        self._free = threading.Condition()
        self._threads: ThreadPoolExecutor | None = None
        self._running = 0

    def run(self, key: str, payload: bytes, configs: list[dict[str, Any]],
            timeout: float | None) -> list[Outcome]:
        if self.width == 1:   # one process, in order
            out = []
            # taken like any task's: a group of replays may hold it (run_grouped)
            worker = self._take(avoid=None)
            try:
                for i, config in enumerate(configs):
                    self._report(i, 1, len(configs) - i - 1)
                    outcome = _timed(worker, key, payload, config, timeout)
                    if isinstance(outcome[0], WorkerDied):
                        # the same retry as on n processes, on the fresh process that
                        # replaces the dead one: the answer must not depend on the scale
                        outcome = _again(worker, key, payload, config, timeout, outcome)
                    out.append(outcome)
            finally:
                self._give(worker)
            self._report(len(configs), 0, 0)
            return out
        futures = [self._pool().submit(self._one, key, payload, c, timeout)
                   for c in configs]
        pending = set(futures)
        while pending:
            done = len(futures) - len(pending)
            running = min(self._running, len(pending))
            self._report(done, running, len(pending) - running)
            _, pending = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
        self._report(len(futures), 0, 0)
        return [f.result() for f in futures]

    def run_grouped(self, key: str, payload: bytes, configs: list[dict[str, Any]],
                    timeout: float | None, size: int) -> list[Later]:
        out: list[Later] = []
        for start in range(0, len(configs), size):
            group = configs[start:start + size]
            future = self._pool().submit(self._group, key, payload, group, timeout)
            out.extend(_part(future, i) for i in range(len(group)))
        return out

    def _pool(self) -> ThreadPoolExecutor:
        """The threads that feed the worker processes, one per process."""
        if self._threads is None:
            self._threads = ThreadPoolExecutor(self.width, thread_name_prefix="cpsprop-full")
        return self._threads

    def _group(self, key: str, payload: bytes, configs: list[dict[str, Any]],
               timeout: float | None) -> list[Outcome]:
        """A group of runs on an idle process, as one task."""
        worker = self._take(avoid=None)
        started = time.perf_counter()
        try:
            outcomes = worker.run_group(key, payload, configs, timeout)
        except SimulationError as exc:   # a death or the deadline: every run's outcome
            return [(exc, time.perf_counter() - started)] * len(configs)
        finally:
            self._give(worker)
        each = (time.perf_counter() - started) / max(1, len(configs))
        return [(outcome, each) for outcome in outcomes]

    def _one(self, key: str, payload: bytes, config: dict[str, Any],
             timeout: float | None) -> Outcome:
        """One run on an idle process; a death is retried once on another one."""
        worker = self._take(avoid=None)
        try:
            outcome = _timed(worker, key, payload, config, timeout)
        finally:
            self._give(worker)
        first = outcome[0]
        if not isinstance(first, WorkerDied):
            return outcome
        other = self._take(avoid=worker)
        try:
            return _again(other, key, payload, config, timeout, outcome)
        finally:
            self._give(other)

    def _take(self, avoid: FullWorker | None) -> FullWorker:
        with self._free:
            while True:
                choices = [w for w in self._idle if w is not avoid]
                if choices:
                    self._idle.remove(choices[0])
                    self._running += 1
                    return choices[0]
                self._free.wait()

    def _give(self, worker: FullWorker) -> None:
        with self._free:
            self._idle.append(worker)
            self._running -= 1
            self._free.notify_all()

    def close(self) -> None:
        if self._threads is not None:
            # groups of replays made ahead and never asked for (a replay that
            # stopped at an error) are dropped, not run
            self._threads.shutdown(wait=True, cancel_futures=True)
            self._threads = None
        for worker in self._workers:
            worker.close()


def _done(outcome: Outcome) -> Later:
    return lambda: outcome


def _part(future: Future[list[Outcome]], i: int) -> Later:
    """The outcome of the ``i``-th run of the group ``future`` runs."""
    return lambda: future.result()[i]


def _timed(worker: FullWorker, key: str, payload: bytes, config: dict[str, Any],
           timeout: float | None) -> Outcome:
    started = time.perf_counter()
    try:
        return worker.run(key, payload, config, timeout), time.perf_counter() - started
    except SimulationError as exc:
        return exc, time.perf_counter() - started



def _again(worker: FullWorker, key: str, payload: bytes, config: dict[str, Any],
           timeout: float | None, first: Outcome) -> Outcome:
    """The one retry of a run whose process died (``first``), on ``worker``;
    a second death is a fault that names both."""
    trace, seconds = _timed(worker, key, payload, config, timeout)
    died = first[0]
    if isinstance(trace, WorkerDied) and isinstance(died, WorkerDied):
        return WorkerDied(f"{trace}; it had died on a worker process before "
                          f"({_words(died)})", config=dict(config)), seconds + first[1]
    return trace, seconds

def _words(exc: BaseException) -> str:
    """An error's message without the configuration the stages print anyway."""
    return exc.args[0] if exc.args else str(exc)


class DaskCluster(Executor):
    """The workers of a Dask distributed scheduler at ``address``."""

    def __init__(self, address: str) -> None:
        super().__init__()
        distributed = import_distributed()
        self.address = address
        self._distributed = distributed
        try:
            self._client = distributed.Client(address, timeout=CONNECT_TIMEOUT,
                                              set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ClusterUnreachable(
                f"--cps-cluster: no Dask scheduler answered at {address} within "
                f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}: {exc})") from None
        workers = self._client.scheduler_info().get("workers", {})
        self.width = max(1, len(workers))

    def run(self, key: str, payload: bytes, configs: list[dict[str, Any]],
            timeout: float | None) -> list[Outcome]:
        futures = [self._submit(key, payload, config) for config in configs]
        out: list[Outcome | None] = [None] * len(configs)
        retried: set[int] = set()
        limit = hard_limit(timeout)
        # every run one after the other, plus a start-up: a bound no healthy
        # cluster reaches, so that only a dead or wedged one hits it
        deadline = None if limit is None else \
            time.monotonic() + START_TIMEOUT + limit * len(configs)
        lost_since: float | None = None
        started = time.perf_counter()
        while any(o is None for o in out):
            for i, future in enumerate(futures):
                if out[i] is None and future.done():
                    if self._dead_worker(future) and i not in retried:
                        retried.add(i)
                        futures[i] = self._submit(key, payload, configs[i])
                        continue
                    out[i] = self._outcome(future, configs[i], i in retried)
            left = sum(o is None for o in out)
            running = min(self.width, left)
            self._report(len(out) - left, running, left - running)
            if not left:
                break
            now = time.monotonic()
            lost_since = None if self._client.status == "running" else (lost_since or now)
            reason = None
            if lost_since is not None and now - lost_since > LOST_GRACE:
                reason = SimulationError(f"the connection to the Dask scheduler at "
                                         f"{self.address} was lost for {LOST_GRACE:g} s "
                                         f"while the run was out")
            elif deadline is not None and now > deadline:
                reason = SimulationTimeout(f"the Dask cluster at {self.address} did not "
                                           f"return the run within {deadline - started:.0f} s")
            if reason is not None:
                for i, future in enumerate(futures):
                    if out[i] is None:
                        with contextlib.suppress(Exception):
                            future.cancel()
                        out[i] = (type(reason)(str(reason), config=dict(configs[i])),
                                  time.perf_counter() - started)
                break
            time.sleep(POLL)
        return [o for o in out if o is not None]

    def _submit(self, key: str, payload: bytes, config: dict[str, Any]) -> Any:
        # the payload goes with each task (not scattered: data held by a worker
        # is lost with it, and would fail the retry); a worker unpickles it once
        return self._client.submit(run_on_cluster, key, payload, list(sys.path), config,
                                   pure=False)

    def _dead_worker(self, future: Any) -> bool:
        """Whether the task failed because its worker was lost (not the model)."""
        if future.status != "error":
            return False
        exc = future.exception()
        return isinstance(exc, (self._distributed.KilledWorker, OSError))

    def _outcome(self, future: Any, config: dict[str, Any], retried: bool) -> Outcome:
        if future.status == "finished":
            status, value, seconds = future.result()
            if status == "ok":
                return value, seconds
            return decode_error(value, config), seconds
        exc = future.exception() if future.status == "error" else None
        again = "; it had been retried once on another worker" if retried else ""
        if exc is not None and self._dead_worker(future):
            return WorkerDied(f"the Dask worker running the full model was lost "
                              f"({type(exc).__name__}: {exc}){again}", config=dict(config)), 0.0
        return SimulationError(f"the Dask cluster at {self.address} failed the run "
                               f"({future.status}: {type(exc).__name__ if exc else ''} "
                               f"{exc or ''}){again}", config=dict(config)), 0.0

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._client.close(timeout=CONNECT_TIMEOUT)


class ClusterUnreachable(Exception):
    """No scheduler at the address given (the session makes it a usage error)."""


def import_distributed() -> Any:
    """The ``distributed`` package, or an error naming the extra to install."""
    try:
        import distributed
    except ImportError as exc:
        raise ClusterUnreachable(
            f"--cps-cluster needs the Dask distributed package: install the extra "
            f"pytest-cpsprop[dask] ({exc})") from None
    return distributed


#: per worker process: the Systems it has loaded, by key; one run at a time
#: in a process, since a System's components are one set of objects
_RUNNERS: dict[str, Any] = {}
_ONE_AT_A_TIME = threading.Lock()


def run_on_cluster(key: str, payload: bytes, path: list[str],
                   config: dict[str, Any]) -> tuple[str, Any, float]:
    """The task a Dask worker runs: load the System once, run ``config``, and
    reply as data (``ok`` and the trace, or ``error`` and the fault)."""
    with _ONE_AT_A_TIME:
        started = time.perf_counter()
        try:
            runner = _RUNNERS.get(key)
            if runner is None:
                # the submitter's import path, where it exists here too: the
                # same environment (docs/scale.md) finds the same modules
                sys.path.extend(p for p in path if p not in sys.path and os.path.isdir(p))
                runner = _RUNNERS[key] = pickle.loads(payload)
            return "ok", runner(config), time.perf_counter() - started
        except Exception as exc:   # a user's fault: data, the worker lives on
            return "error", encode_error(exc), time.perf_counter() - started
        except SystemExit as exc:   # in a local worker, the process's exit status
            return "error", encode_error(SimulationError(
                f"the full model called sys.exit({exc.code!r}) on a Dask worker")), \
                time.perf_counter() - started


def session_cores() -> int:
    """The cores one pytest process may count on: those it may run on (its
    CPU affinity, where the platform has one), shared evenly by the
    session's xdist workers (which export ``PYTEST_XDIST_WORKER_COUNT``)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:   # no affinity on macOS and Windows
        cores = os.cpu_count() or 1
    try:
        sessions = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    except ValueError:
        sessions = 1
    return max(1, cores // sessions)


def make_executor(workers: int, cluster: str | None) -> Executor:
    """The executor a run asks for: a cluster, or ``workers`` local processes."""
    if cluster is not None:
        return DaskCluster(cluster)
    return LocalWorkers(workers)
