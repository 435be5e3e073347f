"""Full-model runs in a worker process: nothing a simulator does can end the session.

A full model is the user's heaviest and least trusted code: a physics engine,
bindings to C, sometimes a software-in-the-loop autopilot. Run in the pytest
process, a ``sys.exit`` in it ends the session, an ``os._exit(0)`` ends it
with exit status 0 and no output, a segmentation fault loses every
counterexample, and a loop that swallows the timeout's exception hangs.

So full-model runs go to one spawned worker process, reused from run to run
(the simulator's start-up is paid once). The parent waits for each run with a
hard deadline: past it the worker is killed and the run is a timeout; a worker
that dies (exit, signal, out of memory) makes the run a fault that names the
cause; a fresh worker takes the next run. The System travels to the worker
once, pickled; one that cannot be pickled (a component class defined inside a
function) runs in-process, and a note says so.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import signal
import sys
import time
from typing import Any

from .component import Trace
from .errors import SimulationError, SimulationTimeout, missing_module

#: seconds a worker may take to start and load a System before its first run
START_TIMEOUT = 120.0

#: the variables that size the thread pools of the BLAS and OpenMP runtimes
#: numpy and scipy load (OpenBLAS, MKL, BLIS, Accelerate, OpenMP, numexpr)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


class WorkerDied(SimulationError):
    """The process running a full run died (exit, signal, out of memory): the
    run may be retried elsewhere (``executor.py``), unlike the model's own error."""


class FullWorker:
    """One worker process for full-model runs; started on first use.

    ``threads``, when given, caps the BLAS and OpenMP thread pools of the
    process (:data:`THREAD_VARIABLES`, unless the user set them): several
    workers side by side, each letting numpy's BLAS start a thread per core,
    would run more threads than there are cores, and a dense solve in a full
    model then slows several times over instead of running in parallel.
    """

    def __init__(self, threads: int | None = None) -> None:
        self.threads = threads
        self._process: Any = None
        self._conn: Any = None
        self._loaded: set[str] = set()
        self.notes: list[str] = []

    def run(self, key: str, payload: bytes, config: dict[str, Any],
            timeout: float | None) -> Trace:
        """One full run of ``config`` by ``payload`` (a pickled callable
        ``config -> Trace``, ``harness.FullRunner``), known to the worker as ``key``."""
        self._ensure()
        if key not in self._loaded:
            self._call(("load", key, payload), START_TIMEOUT, config)
            self._loaded.add(key)
        # the scheduler inside checks the clock too; this deadline is the hard one
        limit = None if timeout is None else timeout * 1.1 + 1.0
        reply = self._call(("run", key, config), limit, config, timeout)
        assert isinstance(reply, Trace)
        return reply

    def run_group(self, key: str, payload: bytes, configs: list[dict[str, Any]],
                  timeout: float | None) -> list[Trace | SimulationError]:
        """Runs of ``configs`` one after the other in one round trip, for runs
        too short to pay for a round trip each (a store's replays on the
        surrogate). A run's own fault is its outcome, and the others go on; a
        death of the worker or the group's deadline (``timeout`` per run)
        raises, for the whole group, as in :meth:`run`."""
        self._ensure()
        if key not in self._loaded:
            self._call(("load", key, payload), START_TIMEOUT, {})
            self._loaded.add(key)
        limit = None if timeout is None else (timeout * 1.1 + 1.0) * len(configs)
        reply = self._call(("group", key, configs), limit, {}, timeout)
        return [value if status == "ok" else decode_error(value, config)
                for (status, value), config in zip(reply, configs, strict=True)]

    def close(self) -> None:
        if self._process is not None:
            with contextlib.suppress(OSError, ValueError):
                self._conn.send(("stop",))
            self._process.join(timeout=2.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join(timeout=2.0)
        self._process = self._conn = None
        self._loaded.clear()

    # -- the protocol ---------------------------------------------------------------
    def _ensure(self) -> None:
        if self._process is not None and self._process.is_alive():
            return
        context = multiprocessing.get_context("spawn")
        parent, child = context.Pipe()
        process = context.Process(target=_serve, args=(child, list(sys.path), self.threads),
                                  daemon=True, name="cpsprop-full-model")
        try:
            process.start()
        except BaseException:   # e.g. started while the main module is being imported
            parent.close()
            raise
        finally:
            child.close()
        # kept only once started: close() then always has a process and its pipe
        self._process, self._conn, self._loaded = process, parent, set()

    def _call(self, message: tuple[Any, ...], limit: float | None,
              config: dict[str, Any], timeout: float | None = None) -> Any:
        started = time.monotonic()
        try:
            self._conn.send(message)
            ready = self._conn.poll(limit)
        except (OSError, ValueError, EOFError):
            ready = True   # the worker is gone: recv below says how
        if not ready:
            self._kill()
            raise SimulationTimeout(
                f"full run exceeded {timeout if timeout is not None else limit:g} s of "
                f"wall time: the worker process running it was killed after "
                f"{time.monotonic() - started:.1f} s", config=dict(config))
        try:
            status, value = self._conn.recv()
        except (EOFError, OSError, pickle.UnpicklingError):
            cause = self._death()
            raise WorkerDied(f"the full model's worker process died during the run "
                             f"({cause})", config=dict(config)) from None
        if status == "ok":
            return value
        raise decode_error(value, config)

    def _kill(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._process.join(timeout=5.0)
        self._process = self._conn = None
        self._loaded = set()

    def _death(self) -> str:
        """Why the worker died, in words; it is then forgotten."""
        process = self._process
        if process is not None:
            process.join(timeout=5.0)
        code = None if process is None else process.exitcode
        self._process = self._conn = None
        self._loaded = set()
        if code is None:
            return "no exit status"
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            return f"killed by {name}"
        return f"it exited with status {code}"


def _serve(conn: Any, path: list[str], threads: int | None = None) -> None:
    """The worker: load Systems, run them on the full model, reply."""
    sys.path[:] = path
    if threads is not None:
        # before any System is unpickled, so before numpy loads its BLAS
        for name in THREAD_VARIABLES:
            os.environ.setdefault(name, str(threads))
    runners: dict[str, Any] = {}
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message[0] == "stop":
            return
        try:
            if message[0] == "load":
                _, key, payload = message
                runners[key] = pickle.loads(payload)
                conn.send(("ok", None))
            elif message[0] == "group":
                _, key, configs = message
                conn.send(("ok", [_reply(runners[key], c) for c in configs]))
            else:
                _, key, config = message
                conn.send(("ok", runners[key](config)))
        except Exception as exc:  # a user's fault: sent back as data, the worker lives on
            conn.send(("error", encode_error(exc)))


def _reply(runner: Any, config: dict[str, Any]) -> tuple[str, Any]:
    """One run of a group as data: ``ok`` and the trace, or ``error`` and the fault."""
    try:
        return "ok", runner(config)
    except Exception as exc:   # this run's fault; the group's other runs go on
        return "error", encode_error(exc)


def encode_error(exc: BaseException) -> tuple[str, str, dict[str, Any]]:
    """A user's fault in a worker as plain data (a user's exception class may
    not unpickle in the parent): its kind, its words, the fields it named."""
    fields = {k: getattr(exc, k, None) for k in ("component", "time", "config")}
    fields["missing"] = missing_module(exc)   # the parent says "not installed"
    text = str(exc) if isinstance(exc, SimulationError) else f"{type(exc).__name__}: {exc}"
    return type(exc).__name__, text, fields


def decode_error(value: tuple[str, str, dict[str, Any]],
                 config: dict[str, Any]) -> SimulationError:
    """The exception :func:`encode_error` describes, as the parent raises it."""
    kind, message_text, fields = value
    cls = SimulationTimeout if kind == "SimulationTimeout" else SimulationError
    error = cls(message_text, component=fields.get("component"),
                time=fields.get("time"), config=fields.get("config") or dict(config))
    missing = fields.get("missing")
    if missing:
        error.__cause__ = ModuleNotFoundError(f"No module named {missing!r}", name=missing)
    return error
