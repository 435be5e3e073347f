"""Escalation: judge a configuration on the full model.

A surrogate counterexample is only a lead until the full model (every
component at full fidelity, PyBullet where the system has it) violates the
same property on the same configuration. The outcome is one of ``confirmed``,
``not_reproduced`` (a surrogate mismatch: a failure of its own kind, never a
pass), ``skipped`` (with the reason), ``error`` or ``timeout``.

The wall-clock budget is enforced twice: the scheduler checks the clock once a
simulated second, and on POSIX main threads an interval timer interrupts a
component that hangs inside a step.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from typing import Any, Callable, Iterator, Mapping

from . import results as R
from .errors import CpsError, SimulationError, SimulationTimeout


def judge_full(run_full: Callable[[Mapping[str, Any]], Any], judge: Callable,
               config: Mapping[str, Any], timeout: float | None) -> R.Verdict:
    """Run ``config`` on the full model and return its verdict (never raises a
    user fault: faults become ``error``/``timeout`` verdicts with the reason)."""
    started = time.perf_counter()
    try:
        with _alarm(timeout):
            trace = run_full(config)
        judgement = judge(trace)
    except SimulationTimeout as exc:
        return R.Verdict(R.TIMEOUT, seconds=time.perf_counter() - started, reason=str(exc))
    except (SimulationError, CpsError) as exc:
        missing = _missing_module(exc)
        if missing:
            return R.Verdict(R.SKIPPED, seconds=time.perf_counter() - started,
                             reason=f"{missing} not installed")
        return R.Verdict(R.ERROR, seconds=time.perf_counter() - started, reason=str(exc))
    seconds = time.perf_counter() - started
    verdict = R.CONFIRMED if judgement.violated else R.SATISFIED
    return R.Verdict(verdict, robustness=judgement.robustness, seconds=seconds,
                     first_violation_s=judgement.first_violation_s)


def escalate(run_full, judge, config, timeout) -> R.Verdict:
    """Full verdict for a surrogate counterexample."""
    verdict = judge_full(run_full, judge, config, timeout)
    if verdict.verdict == R.SATISFIED:
        verdict.verdict = R.NOT_REPRODUCED
        verdict.reason = (f"the full model satisfies the property on this configuration "
                          f"(robustness {verdict.robustness:.4g}): the surrogate disagrees "
                          f"with the full model here")
    return verdict


def conformance(configs, run_surrogate_judged, run_full, judge, timeout) -> dict[str, Any]:
    """Both fidelities on each configuration; count agreements and misses.

    A miss is a configuration the full model violates but the surrogate
    satisfies: the surrogate would hide a real bug there. Configurations the
    full model could not judge (error, timeout, skipped) are kept as faults,
    outside the agreement count.
    """
    judged, faults = [], []
    for config in configs:
        s = run_surrogate_judged(config)
        f = judge_full(run_full, judge, config, timeout)
        if f.verdict in (R.ERROR, R.TIMEOUT, R.SKIPPED):
            faults.append({"config": dict(config), "surrogate": s.robustness,
                           "full": f.verdict, "reason": f.reason})
            continue
        full_violates = f.verdict == R.CONFIRMED
        judged.append({"config": dict(config), "surrogate": s.robustness,
                       "full": f.robustness, "agree": s.violated == full_violates,
                       "missed": full_violates and not s.violated})
    agree = sum(r["agree"] for r in judged)
    return {
        "configs": len(judged),
        "agree": agree,
        "rate": (agree / len(judged)) if judged else None,
        "missed": [r for r in judged if r["missed"]],
        "judged": judged,
        "faults": faults,
    }


def _missing_module(exc: BaseException) -> str | None:
    """The name of a module whose absence caused ``exc``, if that is the cause."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, ModuleNotFoundError):
            return exc.name
        exc = exc.__cause__ or exc.__context__
    return None


@contextlib.contextmanager
def _alarm(timeout: float | None) -> Iterator[None]:
    """Interrupt the block after ``timeout`` seconds where the OS allows it."""
    usable = (timeout is not None and hasattr(signal, "setitimer")
              and threading.current_thread() is threading.main_thread())
    if not usable:
        yield
        return

    def expire(signum, frame):
        raise SimulationTimeout(f"full run exceeded {timeout:g} s of wall time "
                                f"(interrupted inside a component step)")

    previous = signal.signal(signal.SIGALRM, expire)
    # Leave a margin so the scheduler's own, more informative check fires first.
    old_delay, old_interval = signal.setitimer(signal.ITIMER_REAL, timeout * 1.1 + 0.5)
    started = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if old_delay:  # give an outer timer (pytest-timeout) its remaining time back
            remaining = max(old_delay - (time.monotonic() - started), 0.001)
            signal.setitimer(signal.ITIMER_REAL, remaining, old_interval)
