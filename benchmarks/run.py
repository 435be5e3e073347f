"""The benchmarks of pytest-cpsprop, in one run (issue 8).

Usage::

    python benchmarks/run.py [--quick] [--json PATH] [--only SECTION ...] [--profile]

Every figure is taken in this one run, on this machine, so ratios compare like
with like; nothing here is a timed test. The sections (see
``benchmarks/README.md`` for what each figure means and its target):

``surrogate_vs_full``
    median wall seconds of one surrogate run (the parachute property's slice,
    judged) and of one full PyBullet run (judged) on the same configurations
    of the flawed example drone, and their ratio; also the surrogate timed
    back to back, as a search runs it.
``stl_eval``
    rtamt against the numpy STL engine (``benchmarks/stl_eval.measure``).
``time_to_confirmed_s``
    wall time of ``pytest_cpsprop.check()`` on the example's flawed parachute test
    (search, shrink, escalation) until a confirmed counterexample.
``search_vs_random``
    examples to the first violation: the plugin's guided search against
    uniform sampling, on the parachute bug and on a planted narrow band
    (``benchmarks/planted.py``).
``agreement``
    surrogate and full verdicts on a fixed sample of the example's space.
``plugin_overhead``
    ``pytest --collect-only -q`` on 200 ordinary tests, with and without the
    plugin.
``store_scale``
    a store of 10,000 entries (2,000 with ``--quick``) for one test of the
    toy tank: the test's setup (replay) with every status flipping and with
    none, the surrogate's share of it, one parse of the file, the summary
    lines; with ``--store-baseline SRC`` the same runs on another source
    tree of the plugin (the code before, say) for a before/after.
``thermal_condensation``
    cost per step of the battery pack's full thermal network against its
    condensed stand-in (``AffineCondensation``) on the same inputs, their
    ratio, the state dimensions and the largest difference of the mean cell
    temperature (``benchmarks/thermal_condensation.py``).
``scale``
    full-model throughput of one batch on 1 and 2 local worker processes and
    on a 2-worker Dask LocalCluster, the overhead per task, and a projection
    (computed, not measured) of the example's nightly profile on 1, 8 and 64
    workers from its counted full-run batches.

``--quick`` uses smaller samples (the same seeds, prefixes of the same
lists) so that the whole run takes well under two minutes on two cores.
``--profile`` adds a ``profiles`` section: cProfile of one surrogate run, one
full run, one ``check()`` and one guided search on the planted band.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime as _dt
import json
import math
import os
import platform
import pstats
import random
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "example_project"))
sys.path.insert(0, str(HERE))

PHI = ("always((battery < battery_critical and altitude > 1.0) "
       "implies eventually[0:2](deployed > 0.5))")
#: The example's flawed test, as pytest names it: its per-test seed is then the
#: one ``pytest example_project --cps-seed=N`` uses.
FLAWED_NODEID = ("tests/test_parachute.py::"
                 "test_flawed_controller_withholds_the_parachute")
FLAWED_MAX_EXAMPLES = 300   # the marker's budget in example_project/tests

TARGETS = {
    "surrogate_vs_full": (">=", 200.0),
    "time_to_confirmed_s": ("<=", 5.0),
    "search_vs_random.planted": ("<=", 0.2),
    "plugin_overhead": ("<=", 1.05),
    "thermal_condensation": (">=", 10.0),
}

#: Sizes of the two profiles; the seeds are the same in both.
PROFILES = {
    "full": {"svf_configs": 30, "stl_repeats": 7, "ttc_seeds": 9, "search_seeds": 40,
             "search_cap": 2000, "agreement_configs": 200, "overhead_runs": 11,
             "store_entries": 10_000, "scale_configs": 24},
    "quick": {"svf_configs": 8, "stl_repeats": 3, "ttc_seeds": 3, "search_seeds": 20,
              "search_cap": 2000, "agreement_configs": 100, "overhead_runs": 5,
              "store_entries": 2_000, "scale_configs": 8},
}
SVF_SEED = 2031           # configurations of surrogate_vs_full
AGREEMENT_SEED = 2032     # configurations of agreement
STL_TRACE_SEED = 0        # stl_eval.parachute_trace's default seed
SUITE_TESTS = 200         # plugin_overhead's generated suite
STORE_SEED = 2033         # store_scale's stored configurations


# -- the machine ---------------------------------------------------------------
def machine() -> dict[str, Any]:
    from importlib import metadata

    versions = {}
    for name in ("numpy", "hypothesis", "rtamt", "pybullet", "pytest", "pytest-cpsprop"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    return {
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "cpu": _cpu_model(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "packages": versions,
        "git": _git_revision(),
        "load_average_at_start": _load(),
    }


def _load() -> list[float] | None:
    """1, 5 and 15 minute load averages: other work on the machine skews timings."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_revision() -> str | None:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + ("+uncommitted changes" if dirty else "")) or None


# -- imports ---------------------------------------------------------------------
def preload() -> None:
    """Import every local module the run uses before any section starts.

    Hypothesis draws some values from the literals of "local" modules (not in
    site-packages) loaded at the time (``hypothesis.internal.constants_ast``),
    so the guided search depends on what is imported. Loading everything
    first makes each section's figures the same with or without ``--only``.
    """
    import contextlib
    import importlib
    import pkgutil

    import pytest_cpsprop

    for info in pkgutil.iter_modules(pytest_cpsprop.__path__):
        # an optional extra (matplotlib...) may be missing
        with contextlib.suppress(ImportError):
            importlib.import_module(f"pytest_cpsprop.{info.name}")
    import planted  # noqa: F401
    import stl_eval  # noqa: F401
    import thermal_condensation  # noqa: F401
    import transference  # noqa: F401

    import drone.model  # noqa: F401


def local_float_constants(low: float, high: float) -> dict[str, Any] | None:
    """Float literals Hypothesis may draw from local modules, inside [low, high]."""
    try:
        from hypothesis.internal.conjecture.providers import _get_local_constants
    except ImportError:  # a Hypothesis without local constants
        return None
    floats = sorted(float(x) for x in _get_local_constants().floats)
    return {"local_floats": len(floats),
            "inside": [x for x in floats if low <= x <= high]}


# -- the pipeline outside pytest ------------------------------------------------
def make_checker(system, prop: str):
    """The property compiled for the system, as a marked test compiles it."""
    from pytest_cpsprop import prepare

    return prepare(system, prop)


def run_check(system, prop: str, store: Path, *, nodeid: str, seed: int = 0,
              max_examples: int | None = None, name: str | None = None):
    """What the marked test ``nodeid`` computes, with an empty store."""
    from pytest_cpsprop import check

    return check(system, prop, nodeid=nodeid, seed=seed, store=store, name=name,
                 max_examples=max_examples or 100)


def drone(patched: bool | None):
    from drone.model import build_system

    return build_system(patched=patched)


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    started = time.perf_counter()
    value = fn()
    return time.perf_counter() - started, value


def _median(xs):
    return statistics.median(xs) if xs else None


# -- surrogate_vs_full -----------------------------------------------------------
def surrogate_vs_full(n_configs: int, store: Path) -> dict[str, Any]:
    ch = make_checker(drone(False), PHI)
    space = ch.system.space
    rng = random.Random(SVF_SEED)
    configs = [space.sample(rng) for _ in range(n_configs)]
    # Warm-up (imports, the first PyBullet client, numpy's first calls): not counted.
    warm_s, _ = _timed(lambda: ch.judge(configs[0]))
    warm_f, _ = _timed(lambda: ch.judge(configs[0], "full"))
    rows = []
    for c in configs:
        ts, s = _timed(lambda c=c: ch.judge(c))
        trace = ch.run(c)
        tj, _ = _timed(lambda trace=trace: ch.oracle.judge(trace))
        tf, f = _timed(lambda c=c: ch.judge(c, "full"))
        rows.append({"surrogate_s": ts, "surrogate_judge_s": tj, "full_s": tf,
                     "surrogate_robustness": s.robustness, "full_robustness": f.robustness})
    # The same surrogate runs again, one after the other, as a search runs them:
    # no PyBullet run in between to evict the caches.
    for row, c in zip(rows, configs, strict=True):
        row["surrogate_back_to_back_s"], _ = _timed(lambda c=c: ch.judge(c))
    # ... and stepped every tick, what skipping ahead saves (judging excluded)
    schedule = ch.surrogate.schedule   # the same slice, without skipping ahead
    for row, c in zip(rows, configs, strict=True):
        complete = space.complete(c)
        row["surrogate_stepped_s"], _ = _timed(lambda complete=complete: schedule.run(
            complete, seconds=ch.seconds, fidelity="surrogate",
            record=ch.slice.property_signals))
    sur = _median([r["surrogate_s"] for r in rows])
    full = _median([r["full_s"] for r in rows])
    back_to_back = _median([r["surrogate_back_to_back_s"] for r in rows])
    _, target = TARGETS["surrogate_vs_full"]
    ratio = full / sur
    return {
        "surrogate_s": sur,
        "full_s": full,
        "ratio": ratio,
        "target": target,
        "target_met": ratio >= target,
        "surrogate_judge_s": _median([r["surrogate_judge_s"] for r in rows]),
        "back_to_back": {"surrogate_s": back_to_back, "ratio": full / back_to_back},
        "stepped_s": _median([r["surrogate_stepped_s"] for r in rows]),
        "simulated_s": ch.seconds,
        "configs": len(configs),
        "slice": [c.label for c in ch.slice.components],
        "full_components": [c.label for c in ch.system.components],
        "warmup_s": {"surrogate": warm_s, "full": warm_f},
        "runs": rows,
        "seeds": {"configurations": SVF_SEED},
        "how": "space.sample(random.Random(seed)) of build_system(patched=False); "
               "surrogate = prepare(...).judge(c), full = prepare(...).judge(c, 'full'), "
               "timed in turn on each configuration (ratio), then the surrogate runs "
               "again one after another (back_to_back), and the surrogate's run "
               "stepped every tick, unjudged (stepped_s); one warm-up run of each "
               "excluded; medians over the configurations",
    }


# -- stl_eval ----------------------------------------------------------------------
def stl_eval(repeats: int) -> dict[str, Any]:
    import stl_eval as bench

    from pytest_cpsprop import stl

    problem = stl.rtamt_problem()
    if problem is not None:  # rtamt is optional (Python < 3.13): nothing to compare with
        return {"skipped": f"rtamt is not available: {problem}", "seeds": {}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # antlr4 under rtamt
        row = bench.measure(10_000, repeats)
    out = {k: float(row[k]) for k in ("rtamt_s", "fast_s", "ratio", "max_abs_diff")}
    out.update(samples=10_000, repeats=repeats, period=bench.PERIOD,
               property=bench.PARACHUTE, seeds={"trace": STL_TRACE_SEED},
               how="benchmarks/stl_eval.measure(10_000, repeats): medians, "
                   "compilation excluded")
    return out


# -- time_to_confirmed_s -------------------------------------------------------------
def time_to_confirmed(seeds: list[int], store_root: Path) -> dict[str, Any]:
    from pytest_cpsprop import FullVerdict

    rows = []
    for seed in seeds:
        store = store_root / f"ttc-{seed}"       # empty: nothing to replay
        store.mkdir(parents=True, exist_ok=True)
        system = drone(False)
        seconds, res = _timed(lambda system=system, store=store, seed=seed: run_check(
            system, PHI, store, nodeid=FLAWED_NODEID, seed=seed,
            max_examples=FLAWED_MAX_EXAMPLES, name="phi (flawed)"))
        full = res.full
        rows.append({
            "seed": seed, "seconds": seconds,
            "confirmed": full is not None and full.verdict == FullVerdict.CONFIRMED,
            "full_verdict": str(full.verdict) if full else None,
            "examples": res.examples,
            "surrogate_s": res.surrogate.seconds if res.surrogate else None,
            "full_s": full.seconds if full else None,
            "error": res.error,
        })
    confirmed = [r["seconds"] for r in rows if r["confirmed"]]
    median = _median(confirmed)
    _, target = TARGETS["time_to_confirmed_s"]
    return {
        "median_s": median,
        "target": target,
        "target_met": median is not None and median <= target and len(confirmed) == len(rows),
        "confirmed": len(confirmed),
        "runs": rows,
        "max_examples": FLAWED_MAX_EXAMPLES,
        "seeds": seeds,
        "how": "pytest_cpsprop.check(build_system(patched=False), PHI, nodeid=<the "
               "example's flawed test>, seed=s) with an empty store; wall time of "
               "check() (preparing the property, search, shrink, escalation); median "
               "over the confirmed runs",
    }


# -- search_vs_random -----------------------------------------------------------------
class FirstViolation:
    """Wraps an evaluate callback: counts simulations up to the first violation.

    After the first violation the search only shrinks; from then on every call
    returns that violation's judgement without simulating, so Hypothesis
    shrinks to its minimal example in a few cheap steps. That changes nothing
    before the first violation, which is all that is counted.
    """

    def __init__(self, judge: Callable) -> None:
        self.judge = judge
        self.calls = 0
        self.first: int | None = None
        self.hit = None

    def __call__(self, config):
        if self.hit is not None:
            return self.hit
        self.calls += 1
        judgement = self.judge(config)
        if judgement.violated:
            self.first = self.calls
            self.hit = judgement
        return judgement


def guided(ch, seed: int, cap: int) -> int | None:
    from pytest_cpsprop.search import Search

    counter = FirstViolation(ch.judge)
    Search(space=ch.system.space, free=ch.slice.params, evaluate=counter, seed=seed,
           max_examples=cap).falsify()
    return counter.first


def uniform(ch, seed: int, cap: int) -> int | None:
    space = ch.system.space
    # What the search holds fixed: the defaults of what the slice does not use.
    fixed = {n: v for n, v in space.defaults().items() if n not in ch.slice.params}
    rng = random.Random(seed)
    for i in range(1, cap + 1):
        if ch.judge(space.sample(rng, fixed=fixed)).violated:
            return i
    return None


def _compare(ch, seeds: list[int], cap: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, method in (("guided", guided), ("random", uniform)):
        started = time.perf_counter()
        firsts = [method(ch, seed, cap) for seed in seeds]
        counted = [cap if f is None else f for f in firsts]
        out[name] = {"median": _median(counted), "capped": sum(f is None for f in firsts),
                     "mean": statistics.fmean(counted), "examples": counted,
                     "seconds": time.perf_counter() - started}
    out["ratio"] = out["guided"]["median"] / out["random"]["median"]
    out["cap"] = cap
    return out


def search_vs_random(seeds: list[int], cap: int, store: Path) -> dict[str, Any]:
    import planted

    parachute = make_checker(drone(False), PHI)
    band = make_checker(planted.build_system(), planted.PROPERTY)
    a = _compare(parachute, seeds, cap)
    a["bug"] = "the example's parachute bug (flawed controller, altitude-gated release)"
    b = _compare(band, seeds, cap)
    _, target = TARGETS["search_vs_random.planted"]
    hidden = local_float_constants(planted.CENTER - planted.WIDTH / 2,
                                   planted.CENTER + planted.WIDTH / 2)
    b.update(hypothesis_local_constants_in_band=hidden)
    b.update(bug=f"planted band: gain within {planted.WIDTH / 2} of {planted.CENTER} "
                 f"in [{planted.GAIN_LOW}, {planted.GAIN_HIGH}]",
             failure_fraction=planted.FAILURE_FRACTION, target=target,
             target_met=b["ratio"] <= target)
    return {
        "parachute": a,
        "planted": b,
        "seeds": seeds,
        "how": "examples (surrogate simulations) up to and including the first "
               "violating one; guided = pytest_cpsprop.search.Search(seed=s, "
               "max_examples=cap).falsify() over the slice's parameters, random = "
               "space.sample(random.Random(s), fixed=defaults of the rest); runs that "
               "find nothing count as the cap; ratio = guided median / random median",
    }


# -- agreement -------------------------------------------------------------------------
def _agreement_rows(configs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Both verdicts on each configuration (runs in a worker process)."""
    ch = make_checker(drone(None), PHI)
    rows = []
    for c in configs:
        s = ch.judge(c)
        row = {"config": c, "surrogate_robustness": s.robustness,
               "surrogate_violated": s.violated}
        try:
            f = ch.judge(c, "full")
        except Exception as exc:  # a full-model fault is not a verdict
            row["error"] = f"{type(exc).__name__}: {exc}"
        else:
            row.update(full_robustness=f.robustness, full_violated=f.violated)
        rows.append(row)
    return rows


def agreement(n_configs: int, workers: int) -> dict[str, Any]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    space = drone(None).space
    rng = random.Random(AGREEMENT_SEED)
    half = n_configs // 2
    configs = [space.sample(rng, boundary=0.5) for _ in range(half)]
    configs += [space.sample(rng) for _ in range(n_configs - half)]
    started = time.perf_counter()
    if workers > 1:  # nothing is timed here: use the cores
        chunks = [configs[i::workers] for i in range(workers)]
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            parts = list(pool.map(_agreement_rows, chunks))
        rows = [parts[i % workers][i // workers] for i in range(len(configs))]
    else:
        rows = _agreement_rows(configs)
    judged = [r for r in rows if "error" not in r]
    agree = sum(r["surrogate_violated"] == r["full_violated"] for r in judged)
    return {
        "configs": len(judged),
        "agree": agree,
        "rate": agree / len(judged) if judged else None,
        "disagreements": [{k: r[k] for k in ("config", "surrogate_robustness",
                                             "full_robustness")}
                          for r in judged if r["surrogate_violated"] != r["full_violated"]],
        "faults": [{"config": r["config"], "error": r["error"]}
                   for r in rows if "error" in r],
        "full_violations": sum(r["full_violated"] for r in judged),
        "surrogate_violations": sum(r["surrogate_violated"] for r in judged),
        "closest_margin": min((min(abs(r["surrogate_robustness"]), abs(r["full_robustness"]))
                               for r in judged), default=None),
        "sampled": {"boundary": half, "uniform": n_configs - half},
        "workers": workers,
        "seconds": time.perf_counter() - started,
        "seeds": {"configurations": AGREEMENT_SEED},
        "how": "build_system() (patched free); space.sample(rng, boundary=0.5) for "
               "the first half, space.sample(rng) for the rest, one random.Random(seed); "
               "prepare(...).judge(c) vs prepare(...).judge(c, 'full')",
    }


# -- plugin_overhead -------------------------------------------------------------------
def _write_suite(root: Path, n_tests: int) -> None:
    root.mkdir(parents=True, exist_ok=True)
    (root / "pytest.ini").write_text("[pytest]\n", encoding="utf-8")
    per_file = 20
    for f in range(math.ceil(n_tests / per_file)):
        body = []
        for i in range(f * per_file, min(n_tests, (f + 1) * per_file)):
            body.append(f"def test_ordinary_{i}():\n    assert {i} + 1 == {i + 1}\n")
        (root / f"test_generated_{f:02d}.py").write_text("\n\n".join(body),
                                                         encoding="utf-8")


def plugin_overhead(runs: int, root: Path) -> dict[str, Any]:
    suite = root / "suite"
    _write_suite(suite, SUITE_TESTS)
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTEST_ADDOPTS", "PYTEST_PLUGINS", "PYTEST_DISABLE_PLUGIN_AUTOLOAD")}
    base = [sys.executable, "-m", "pytest", "--collect-only", "-q"]
    # "lean": the same pair with Hypothesis's own pytest plugin disabled in both.
    # That plugin imports hypothesis at every terminal summary, which makes
    # the common baseline several times the cost of pytest itself.
    lean = ["-p", "no:hypothesispytest"]
    commands = {"with": base, "without": [*base, "-p", "no:cpsprop"],
                "lean_with": [*base, *lean], "lean_without": [*base, *lean, "-p", "no:cpsprop"]}

    def once(cmd):
        """Wall and CPU seconds of one run (CPU: user + system of the child,
        which other work on a busy machine inflates much less than the wall)."""
        started, cpu = time.perf_counter(), _children_cpu()
        proc = subprocess.run(cmd, cwd=suite, env=env, capture_output=True, text=True,
                              timeout=120)
        seconds, cpu = time.perf_counter() - started, _children_cpu() - cpu
        if proc.returncode != 0 or f"{SUITE_TESTS} tests collected" not in proc.stdout:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n"
                               f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        return seconds, cpu

    for cmd in commands.values():  # warm-up: bytecode caches, page cache
        once(cmd)
    times: dict[str, list[float]] = {name: [] for name in commands}
    cpu_times: dict[str, list[float]] = {name: [] for name in commands}
    for i in range(runs):  # interleaved, rotating which goes first
        names = list(commands)
        k = i % len(names)
        for name in names[k:] + names[:k]:
            wall, cpu = once(commands[name])
            times[name].append(wall)
            cpu_times[name].append(cpu)
    med = {name: _median(ts) for name, ts in times.items()}
    cpu_med = {name: _median(ts) for name, ts in cpu_times.items()}
    ratio = med["with"] / med["without"]
    _, target = TARGETS["plugin_overhead"]
    return {
        "with_s": med["with"],
        "without_s": med["without"],
        "ratio": ratio,
        "target": target,
        "target_met": ratio <= target,
        "ratio_of_minima": min(times["with"]) / min(times["without"]),
        "lean": {"with_s": med["lean_with"], "without_s": med["lean_without"],
                 "ratio": med["lean_with"] / med["lean_without"],
                 "note": "both runs with -p no:hypothesispytest"},
        "cpu": {"with_s": cpu_med["with"], "without_s": cpu_med["without"],
                "ratio": cpu_med["with"] / cpu_med["without"],
                "lean_ratio": cpu_med["lean_with"] / cpu_med["lean_without"],
                "note": "medians of the child's user + system CPU seconds"},
        "tests": SUITE_TESTS,
        "runs": runs,
        "times": times,
        "cpu_times": cpu_times,
        "command": "python -m pytest --collect-only -q [-p no:cpsprop]",
        "seeds": {},
        "how": "a generated suite of ordinary tests in a temporary directory with its "
               "own pytest.ini; one warm-up run of each command, then interleaved "
               "subprocess runs; medians of the wall times (the target) and of the "
               "CPU times (no randomness: no seeds)",
    }


# -- profiles (--profile) ------------------------------------------------------------
def _top(profile: cProfile.Profile, n: int = 15) -> list[dict[str, Any]]:
    stats = pstats.Stats(profile)
    rows = []
    for (file, line, fn), (_cc, nc, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        rows.append({"function": f"{Path(file).name}:{line}({fn})", "calls": nc,
                     "tottime": tt, "cumtime": ct})
    rows.sort(key=lambda r: r["tottime"], reverse=True)
    return rows[:n]


def profiles(store: Path) -> dict[str, Any]:
    import planted

    ch = make_checker(drone(False), PHI)
    config = ch.system.space.sample(random.Random(SVF_SEED))
    ch.judge(config)
    ch.judge(config, "full")
    out = {}
    for name, fn in (("surrogate_run", lambda: ch.judge(config)),
                     ("full_run", lambda: ch.judge(config, "full"))):
        prof = cProfile.Profile()
        prof.runcall(fn)
        out[name] = _top(prof)
    store_c = store / "pc"
    store_c.mkdir(parents=True, exist_ok=True)
    system = drone(False)
    prof = cProfile.Profile()
    prof.runcall(lambda: run_check(system, PHI, store_c, nodeid=FLAWED_NODEID,
                                   max_examples=FLAWED_MAX_EXAMPLES))
    out["check"] = _top(prof)
    band = make_checker(planted.build_system(), planted.PROPERTY)
    prof = cProfile.Profile()
    prof.runcall(lambda: guided(band, 0, 2000))
    out["guided_search_planted"] = _top(prof)
    return out


# -- transference ------------------------------------------------------------------------
def held_out_margins(quick: bool) -> dict[str, Any]:
    """benchmarks/transference.py: the plugin's final verdicts on a held-out
    sample at the margins, against the full model (dangerous must be 0), and
    what share of it the policy escalates."""
    import transference

    out = transference.run("quick" if quick else "full")
    for c in out["controllers"].values():
        configs = sum(f["configs"] for f in c["families"].values())
        c["escalated_share"] = {name: f["escalated"] / f["configs"] if f["configs"] else None
                                for name, f in c["families"].items()}
        c["configs"] = configs
    out["seeds"] = {"held_out": out.pop("seed")}
    out["how"] = ("benchmarks/transference.py: margins learned by check(..., conformance=20) "
                  "on an empty store, then decide() on the held-out families and the full "
                  "model's verdict on each")
    return out


# -- worker_overhead ---------------------------------------------------------------------
def worker_overhead(n_configs: int) -> dict[str, Any]:
    """What isolating the full model in a worker process costs per full run:
    the same configurations run in-process and through the worker, in turn."""
    from pytest_cpsprop import prepare
    from pytest_cpsprop.executor import LocalWorkers

    worker = LocalWorkers(1)
    try:
        inprocess = prepare(drone(False), PHI)
        isolated = prepare(drone(False), PHI)
        isolated.executor = worker
        space = inprocess.system.space
        rng = random.Random(SVF_SEED)
        configs = [space.sample(rng) for _ in range(n_configs)]
        start_s, _ = _timed(lambda: isolated.run(configs[0], "full"))   # spawn + load
        inprocess.run(configs[0], "full")                                # warm-up
        rows = []
        for c in configs:
            t_in, a = _timed(lambda c=c: inprocess.run(c, "full"))
            t_w, b = _timed(lambda c=c: isolated.run(c, "full"))
            same = all(bool((a.signals[k] == b.signals[k]).all()) for k in a.signals)
            rows.append({"inprocess_s": t_in, "worker_s": t_w, "same_trace": same})
    finally:
        worker.close()
    inp = _median([r["inprocess_s"] for r in rows])
    wrk = _median([r["worker_s"] for r in rows])
    return {"configs": len(rows), "inprocess_s": inp, "worker_s": wrk,
            "overhead_s": wrk - inp, "ratio": wrk / inp, "start_s": start_s,
            "same_traces": all(r["same_trace"] for r in rows), "runs": rows,
            "seeds": {"configurations": SVF_SEED},
            "how": "prepare(build_system(patched=False), PHI).run(c, 'full') in-process "
                   "and through a FullWorker, alternating; medians; start_s is the "
                   "worker's first run (spawn, imports, loading the System)"}


# -- store_scale -----------------------------------------------------------------------
STORE_TEST = """
import pytest

@pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=10)
def test_tank():
    pass
"""
STORE_CONFTEST = """
import json
import time
import pytest
from toy_plant import tank_system

@pytest.fixture
def patched_tank():
    return tank_system(patched=True)

@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        return (yield)
    finally:
        with open("setup_s.json", "w") as fh:
            json.dump({"setup_s": time.perf_counter() - wall,
                       "setup_cpu_s": time.process_time() - cpu}, fh)
"""
STORE_NODEID = "test_scale.py::test_tank"


def _store_project(root: Path, n_entries: int) -> Path:
    """The toy tank project with ``n_entries`` stored counterexamples of the
    flawed tank, all ``failing``, for a test on the patched one (so each
    replay flips its entry to ``fixed``); returns the store file."""
    from pytest_cpsprop import plainyaml
    from pytest_cpsprop.store import VERSION, file_name, new_entry

    root.mkdir(parents=True, exist_ok=True)
    (root / "toy_plant.py").write_text((ROOT / "tests" / "toy_plant.py").read_text())
    (root / "conftest.py").write_text(STORE_CONFTEST)
    (root / "test_scale.py").write_text(STORE_TEST)
    (root / "pytest.ini").write_text("[pytest]\n")
    rng = random.Random(STORE_SEED)
    entries = [new_entry("always(level < 10.0)",
                         {"level0": rng.uniform(0, 5), "setpoint": rng.uniform(0, 9.5),
                          "gain": rng.uniform(0.1, 2), "alarm_level": rng.uniform(5, 12),
                          "patched": False}, "confirmed", surrogate=-0.1, full="confirmed",
                         full_robustness=-0.1) for _ in range(n_entries)]
    path = root / ".cpsprop" / "store" / file_name(STORE_NODEID)
    path.parent.mkdir(parents=True)
    path.write_text("# pytest-cpsprop counterexample store: review and commit it.\n"
                    + plainyaml.dump({"version": VERSION, "nodeid": STORE_NODEID,
                                      "entries": entries}), encoding="utf-8")
    return path


def _store_run(root: Path, store_file: Path, source: Path | None,
               args: tuple[str, ...] = ()) -> dict[str, Any]:
    """One ``pytest`` subprocess on the store project (plugin from ``source``
    if given, ``args`` added): its setup and wall seconds, surrogate seconds,
    summary lines."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTEST_ADDOPTS", "PYTEST_PLUGINS", "PYTEST_DISABLE_PLUGIN_AUTOLOAD")}
    if source is not None:   # ahead of the editable install's finder
        env["PYTHONPATH"] = str(source)
    def stamp() -> tuple[int, int]:   # a rewrite is a new file (os.replace), same bytes or not
        st = store_file.stat()
        return st.st_ino, st.st_mtime_ns

    before = stamp()
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:randomly",
           "--cps-report=report.json", *args]
    started, cpu = time.perf_counter(), _children_cpu()
    proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True,
                          timeout=900)
    wall, cpu = time.perf_counter() - started, _children_cpu() - cpu
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n"
                           f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    [test] = json.loads((root / "report.json").read_text())["tests"]
    return {**json.loads((root / "setup_s.json").read_text()),
            "wall_s": wall, "cpu_s": cpu,
            "surrogate_s": test["surrogate"]["seconds"],
            "replays": len(test["replays"]),
            "summary_lines": sum(line.startswith("replayed stored")
                                 for line in proc.stdout.splitlines()),
            "stdout_lines": len(proc.stdout.splitlines()),
            "rewritten": stamp() != before}


def _children_cpu() -> float:
    """CPU seconds (user and system) of the finished child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _store_runs(root: Path, n_entries: int, source: Path | None,
                args: tuple[str, ...] = ()) -> dict[str, Any]:
    """The three runs of a store project: statuses flipping on a cold parse
    cache, none flipping (the cache holds what the first run wrote), and
    flipping again on the first file with its parse already kept."""
    path = _store_project(root, n_entries)
    first = path.read_bytes()
    flips = _store_run(root, path, source, args)      # every entry failing -> fixed
    steady = _store_run(root, path, source, args)     # every entry fixed, stays fixed
    path.write_bytes(first)
    _keep_parse(root, path)   # as a run that read the file and changed nothing would
    warm = _store_run(root, path, source, args)       # failing -> fixed, parse kept
    return {"flips": flips, "no_flips": steady, "warm_flips": warm,
            "file_bytes": path.stat().st_size}


def _keep_parse(root: Path, path: Path) -> None:
    """Keep the parse of the store file ``path`` in ``root``'s pytest cache."""
    from pytest_cpsprop.parsecache import ParseCache
    from pytest_cpsprop.store import Store

    kept = root / ".pytest_cache" / "d" / "cpsprop-store"   # config.cache.mkdir's
    kept.mkdir(parents=True, exist_ok=True)
    Store(path.parent, parses=ParseCache(lambda: kept)).load(STORE_NODEID)


def _replay_parts(store: Path, sample: int = 2000) -> dict[str, Any]:
    """Where a replay of the store's entries spends its CPU seconds, in this
    process and without workers, each part timed inside the same replay (the
    machine is shared: parts timed minutes apart are not comparable).

    The YAML parse of the file; the replay of all its entries and, inside
    it, the surrogate runs (``Schedule.run``, timed around each call) and the
    oracle's judgements; the rest is the replay's own work (adapting each
    configuration, the harness, the bookkeeping). Then, on ``sample`` of the
    configurations, each run made again and, right after it, the same
    components' resets and steps tick by tick with no checks and no
    recording: what the scheduler adds to the components' own code, scaled
    to the share of the runs it measured."""
    sys.path.insert(0, str(ROOT / "tests"))
    from toy_plant import tank_system

    from pytest_cpsprop.harness import Harness
    from pytest_cpsprop.outcomes import Fidelity
    from pytest_cpsprop.replay import replay
    from pytest_cpsprop.store import Store

    prop = "always(level < 10.0)"
    clock = time.process_time
    started = clock()
    entries = Store(store).load(STORE_NODEID, prop).entries
    parse = clock() - started
    system = tank_system(patched=True)
    harness = Harness(system, prop)
    spent = {"runs": 0.0, "judge": 0.0}

    def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            started = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += clock() - started
        return call

    # instance attributes: only this harness's calls are timed
    harness.surrogate.run = timed("runs", harness.surrogate.run)   # type: ignore[method-assign]
    harness.oracle.judge = timed("judge", harness.oracle.judge)    # type: ignore[method-assign]
    started = clock()
    replay(harness, entries, STORE_NODEID)
    replayed = clock() - started

    schedule = Harness(system, prop).surrogate.schedule
    ticks = math.ceil(harness.seconds * schedule.base - 1e-9)
    configs = [system.space.complete(system.space.adapt(e["config"]))
               for e in entries[:sample]]
    run_s = step_s = 0.0
    for c in configs:
        started = clock()
        schedule.run(c, seconds=harness.seconds, fidelity=Fidelity.SURROGATE,
                     record=harness.recorded)
        between = clock()
        bus = dict.fromkeys([*schedule.written, *schedule.unwritten], 0.0)
        for comp in schedule.ordered:
            bus.update(comp.reset(dict(c)))
        for tick in range(ticks):
            t = tick / schedule.base
            for _, step, _fits in schedule.table[tick % schedule.period]:
                bus.update(step(t, bus))
        run_s += between - started
        step_s += clock() - between
    steps = spent["runs"] * step_s / run_s
    return {"parse_cpu_s": parse, "replay_cpu_s": replayed, "runs_cpu_s": spent["runs"],
            "judge_cpu_s": spent["judge"],
            "outside_runs_cpu_s": replayed - spent["runs"] - spent["judge"],
            "steps_cpu_s": steps, "scheduler_cpu_s": spent["runs"] - steps,
            "entries": len(entries), "sample": len(configs)}


def store_scale(n_entries: int, root: Path, baseline: Path | None) -> dict[str, Any]:
    import yaml

    from pytest_cpsprop.parsecache import ParseCache
    from pytest_cpsprop.store import Store

    out: dict[str, Any] = {"entries": n_entries, **_store_runs(root / "now", n_entries, None)}
    out["workers_2"] = _store_runs(root / "workers2", n_entries, None, ("--cps-workers=2",))
    store = root / "now" / ".cpsprop" / "store"
    out["one_parse_s"] = _median([_timed(lambda: Store(store).load(STORE_NODEID))[0]
                                  for _ in range(3)])
    cpu = time.process_time()
    Store(store).load(STORE_NODEID)
    out["one_parse_cpu_s"] = time.process_time() - cpu
    kept = root / "now" / ".pytest_cache" / "d" / "cpsprop-store"
    out["kept_parse_s"] = _median([_timed(lambda: Store(
        store, parses=ParseCache(lambda: kept)).load(STORE_NODEID))[0] for _ in range(3)])
    out["libyaml"] = bool(getattr(yaml, "__with_libyaml__", False))
    out["parts"] = _replay_parts(store)
    if baseline is not None:
        out["baseline"] = {"source": str(baseline),
                           **_store_runs(root / "baseline", n_entries, baseline)}
    out.update({
        "seeds": {"configurations": STORE_SEED},
        "command": "python -m pytest -q -p no:randomly --cps-report=report.json, three "
                   "times, in a generated project (workers_2: with --cps-workers=2)",
        "how": "the toy tank (tests/toy_plant.py), one test on the patched tank whose "
               "store holds N confirmed counterexamples of the flawed one (uniform "
               "configurations), all failing: the first run (flips) flips every status "
               "to fixed on an empty pytest cache, the second (no_flips) flips none, "
               "its parse kept by the first run's write; then the first file is put "
               "back, its parse kept (one Store.load through the project's cache "
               "directory), and the third (warm_flips) flips every status again. "
               "Default options (the replay in the pytest process); workers_2: the "
               "same runs with --cps-workers=2 (the replay shared with two worker "
               "processes, in groups). setup_s, setup_cpu_s: wall and "
               "CPU seconds of the test's setup (replay, then a 10-example search) in "
               "the pytest process, taken by a conftest hook (a worker process's CPU "
               "is not in setup_cpu_s); surrogate_s: the report's surrogate seconds "
               "(wall: the N replays' simulations and the search's); wall_s, cpu_s: "
               "the whole subprocess with its worker processes, which includes the "
               "store write at teardown; one_parse_s: Store.load of the file in a "
               "fresh Store without a parse cache (median of 3), one_parse_cpu_s its "
               "CPU seconds once; kept_parse_s: the same through the kept parse "
               "(median of 3); summary_lines: 'replayed stored' lines on stdout; "
               "parts: CPU seconds of one replay of the file's entries in the "
               "benchmark process (no workers), each part timed inside that replay: "
               "parse (one YAML parse of the file), replay (all of it), runs (the "
               "surrogate's Schedule.run calls), judge (the oracle's), outside_runs "
               "(replay - runs - judge: adapting, the harness, bookkeeping); steps: "
               "the runs' share spent in the components' own resets and steps, from "
               "2,000 runs each followed at once by the same steps with no scheduler "
               "around them; scheduler = runs - steps. "
               "The machine is shared: compare CPU seconds, and wall seconds only "
               "within one run of the section"})
    return out
# -- scale ---------------------------------------------------------------------------
SCALE_SEED = 2033         # configurations of scale
SCALE_WORKERS = (1, 8, 64)
#: seconds of the paper's full trace: what the nightly would cost with a full
#: model that slow (the example's PyBullet model takes about 0.3 s)
PAPER_FULL_RUN_S = 24.7


def scale(n_configs: int, root: Path, nightly_args: tuple[str, ...]) -> dict[str, Any]:
    """Full-model throughput on 1 and 2 local worker processes and on a
    2-worker Dask LocalCluster (the same batch, the same traces), the overhead
    per task, and a projection of the example's nightly profile."""
    from pytest_cpsprop import prepare
    from pytest_cpsprop.executor import DaskCluster, LocalWorkers

    space = drone(False).space
    rng = random.Random(SCALE_SEED)
    configs = [space.sample(rng) for _ in range(n_configs)]
    inprocess = prepare(drone(False), PHI)
    inprocess.run(configs[0], "full")   # warm-up
    reference = [inprocess.run(c, "full") for c in configs]
    per_runs = []
    executors: dict[str, Callable[[], Any]] = {
        "local_1": lambda: LocalWorkers(1), "local_2": lambda: LocalWorkers(2)}
    cluster = _local_cluster()
    if cluster is not None:
        executors["dask_local_2"] = lambda: DaskCluster(cluster.scheduler_address)
    rows = {}
    try:
        for name, make in executors.items():
            executor = make()
            try:
                harness = prepare(drone(False), PHI)
                harness.executor = executor
                assert harness.isolated()
                # every worker spawned and the System loaded on each before timing
                harness.run_full(configs[:2 * executor.width])
                # side by side: the same runs in-process, then on the executor
                serial, _ = _timed(lambda: [inprocess.run(c, "full") for c in configs])
                wall, outcomes = _timed(lambda h=harness: h.run_full(configs))
            finally:
                executor.close()
            same = all(_same_trace(a, b) for a, (b, _) in zip(reference, outcomes,
                                                                strict=True))
            width, run_s = executor.width, serial / len(configs)
            per_runs.append(run_s)
            rows[name] = {"workers": width, "wall_s": wall, "inprocess_wall_s": serial,
                          "runs_per_s": len(configs) / wall,
                          "speedup": serial / wall,
                          "overhead_s": wall * width / len(configs) - run_s,
                          "same_traces": same}
    finally:
        if cluster is not None:
            cluster.close()
    nightly = _nightly(root, nightly_args)
    batches = nightly["batches"]
    # the measured one-worker night, less its full runs, is what no worker count changes
    per_run = _median(per_runs)
    serial_part = max(0.0, nightly["wall_s"] - sum(batches) * (per_run + max(
        0.0, rows["local_1"]["overhead_s"])))
    remote = rows.get("dask_local_2", rows["local_2"])
    cost = per_run + max(0.0, remote["overhead_s"])
    projection = {str(w): serial_part + sum(math.ceil(b / w) for b in batches) * cost
                  for w in SCALE_WORKERS if w > 1}
    slow = PAPER_FULL_RUN_S + cost - per_run
    at_paper = {str(w): serial_part + sum(math.ceil(b / w) for b in batches) * slow
                for w in SCALE_WORKERS}
    return {"configs": len(configs), "inprocess_s": per_run, "executors": rows,
            "nightly": {"command": " ".join(["pytest example_project", *nightly_args]),
                        "full_runs": sum(batches), "batches": len(batches),
                        "largest_batch": max(batches, default=0),
                        "measured_wall_s": nightly["wall_s"],
                        "outside_full_runs_s": serial_part, "per_run_cost_s": cost,
                        "batch_sizes": batches, "projected_wall_s": projection,
                        "paper_run_s": PAPER_FULL_RUN_S,
                        "projected_wall_s_at_paper_run": at_paper},
            "seeds": {"configurations": SCALE_SEED},
            "how": "the same configurations of the flawed drone, run by Harness.run_full "
                   "on each executor after a warm-up batch (spawn, load), just after the "
                   "same runs in-process; overhead per task = executor wall x workers / "
                   "runs - in-process wall / runs; inprocess_s is the median of the "
                   "in-process walls / runs; the nightly "
                   "profile is `pytest example_project --cps-full` on one worker, its "
                   "full-run batches counted (benchmarks/count_full_runs.py); PROJECTION, "
                   "not a measurement: its time outside full runs (measured wall - full "
                   "runs x (in-process run + one-worker overhead)) + sum over batches of "
                   "ceil(batch / workers) x (in-process run + the cluster's overhead), i.e. "
                   "each worker on its own core, batches one after another, and near "
                   "misses counted as the one-at-a-time batches one worker makes"}


def _local_cluster() -> Any:
    """A 2-worker Dask LocalCluster on this machine, or None without ``distributed``."""
    try:
        import distributed
    except ImportError:
        return None
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                    dashboard_address=None)


def _same_trace(a: Any, b: Any) -> bool:
    return not isinstance(b, Exception) and a.signals.keys() == b.signals.keys() and all(
        bool((a.signals[k] == b.signals[k]).all()) for k in a.signals)


def _nightly(root: Path, args: tuple[str, ...]) -> dict[str, Any]:
    """The example's nightly profile on one worker: its full-run batches, its wall time."""
    out = root / "nightly.json"
    root.mkdir(parents=True, exist_ok=True)
    here = Path(__file__).resolve().parent
    env = {**os.environ, "CPSPROP_COUNT_FULL_RUNS": str(out),
           "PYTHONPATH": os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-m", "pytest", "example_project", *args, "-q",
                    "-p", "no:cacheprovider", "-p", "count_full_runs",
                    f"--cps-store={root / 'store'}"], cwd=here.parent, env=env,
                   capture_output=True, text=True, timeout=3600, check=False)
    return json.loads(out.read_text())


def thermal(quick: bool) -> dict[str, Any]:
    """The pack's thermal network, full against condensed (issue 17)."""
    import thermal_condensation

    return thermal_condensation.measure(60 if quick else 120, 3 if quick else 5)


# -- the run ---------------------------------------------------------------------------
SECTIONS = ("surrogate_vs_full", "stl_eval", "time_to_confirmed_s", "search_vs_random",
            "agreement", "plugin_overhead", "transference", "worker_overhead", "store_scale",
            "scale", "thermal_condensation")


def run(quick: bool, only: list[str] | None = None, profile: bool = False,
        store_baseline: Path | None = None) -> dict[str, Any]:
    size = PROFILES["quick" if quick else "full"]
    info = machine()
    preload()
    started = time.perf_counter()
    report: dict[str, Any] = {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join(["python", "benchmarks/run.py", *sys.argv[1:]]),
        "profile": "quick" if quick else "full",
        "sizes": size,
        "machine": info,
    }
    with tempfile.TemporaryDirectory(prefix="cpsprop-bench-") as tmp:
        tmp = Path(tmp)
        jobs = {
            "surrogate_vs_full": lambda: surrogate_vs_full(size["svf_configs"], tmp / "svf"),
            "stl_eval": lambda: stl_eval(size["stl_repeats"]),
            "time_to_confirmed_s": lambda: time_to_confirmed(
                list(range(size["ttc_seeds"])), tmp / "ttc"),
            "search_vs_random": lambda: search_vs_random(
                list(range(size["search_seeds"])), size["search_cap"], tmp / "svr"),
            "agreement": lambda: agreement(size["agreement_configs"],
                                           min(2, info["usable_cores"] or 1)),
            "plugin_overhead": lambda: plugin_overhead(size["overhead_runs"], tmp / "ovh"),
            "transference": lambda: held_out_margins(quick),
            "worker_overhead": lambda: worker_overhead(size["svf_configs"]),
            "store_scale": lambda: store_scale(size["store_entries"], tmp / "store",
                                               store_baseline),
            "scale": lambda: scale(size["scale_configs"], tmp / "scale",
                                   ("--cps-full", "--cps-conformance=4") if quick
                                   else ("--cps-full",)),
            "thermal_condensation": lambda: thermal(quick),
        }
        for name in SECTIONS:
            if only and name not in only:
                continue
            print(f"[{name}] ...", file=sys.stderr, flush=True)
            seconds, section = _timed(jobs[name])
            section["machine"] = info
            section["section_seconds"] = seconds
            report[name] = section
        if profile:
            print("[profiles] ...", file=sys.stderr, flush=True)
            report["profiles"] = profiles(tmp / "prof")
    report["total_seconds"] = time.perf_counter() - started
    report["load_average_at_end"] = _load()
    return report


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _mark(section: dict[str, Any]) -> str:
    met = section.get("target_met")
    return "" if met is None else ("  [target met]" if met else "  [TARGET MISSED]")


def summary(report: dict[str, Any]) -> str:
    m = report["machine"]
    lines = [f"pytest-cpsprop benchmarks ({report['profile']}), {report['date']}",
             f"machine: {m['cores']} cores ({m['cpu']}), Python {m['python']}, "
             f"{m['platform']}",
             "packages: " + ", ".join(f"{k} {v}" for k, v in m["packages"].items()),
             f"git: {m['git']}; load average at start {m['load_average_at_start']}", ""]
    s = report.get("surrogate_vs_full")
    if s:
        lines.append(f"surrogate_vs_full   surrogate {_fmt(s['surrogate_s'])} s, full "
                     f"{_fmt(s['full_s'])} s per run ({s['configs']} configs, "
                     f"{s['simulated_s']:.1f} s simulated): ratio {s['ratio']:.1f} "
                     f"(target >= {s['target']:g}){_mark(s)}")
        b = s["back_to_back"]
        lines.append(f"                    surrogate runs back to back {_fmt(b['surrogate_s'])} s: "
                     f"ratio {b['ratio']:.1f}; stepped every tick {_fmt(s['stepped_s'])} s")
    s = report.get("stl_eval")
    if s and "skipped" in s:
        lines.append(f"stl_eval            skipped: {s['skipped']}")
    elif s:
        lines.append(f"stl_eval            rtamt {_fmt(s['rtamt_s'])} s, numpy "
                     f"{_fmt(s['fast_s'])} s on {s['samples']} samples: ratio "
                     f"{s['ratio']:.0f}, max |diff| {_fmt(s['max_abs_diff'])}")
    s = report.get("time_to_confirmed_s")
    if s:
        lines.append(f"time_to_confirmed_s median {_fmt(s['median_s'])} s over seeds "
                     f"{s['seeds']} ({s['confirmed']}/{len(s['runs'])} confirmed; "
                     f"target <= {s['target']:g} s){_mark(s)}")
    s = report.get("search_vs_random")
    if s:
        for key in ("parachute", "planted"):
            b = s[key]
            lines.append(f"search_vs_random    {key:<9} guided median {_fmt(b['guided']['median'])}"
                         f" ({b['guided']['capped']} capped), random median "
                         f"{_fmt(b['random']['median'])} ({b['random']['capped']} capped), "
                         f"cap {b['cap']}, {len(s['seeds'])} seeds: ratio {b['ratio']:.2f}"
                         + (f" (target <= {b['target']:g}){_mark(b)}" if "target" in b else ""))
    s = report.get("agreement")
    if s:
        lines.append(f"agreement           {s['agree']}/{s['configs']} agree (rate "
                     f"{_fmt(s['rate'])}), {s['full_violations']} full-model violations, "
                     f"{len(s['faults'])} faults")
        for d in s["disagreements"]:
            lines.append(f"    disagreement: surrogate {d['surrogate_robustness']:.4g} vs "
                         f"full {d['full_robustness']:.4g} at {d['config']}")
    s = report.get("plugin_overhead")
    if s:
        lines.append(f"plugin_overhead     collect {s['tests']} tests: with {_fmt(s['with_s'])} s,"
                     f" without {_fmt(s['without_s'])} s (median of {s['runs']}): ratio "
                     f"{s['ratio']:.3f} (target <= {s['target']:g}){_mark(s)}")
        lines.append(f"                    without Hypothesis's pytest plugin in both: with "
                     f"{_fmt(s['lean']['with_s'])} s, without {_fmt(s['lean']['without_s'])} s:"
                     f" ratio {s['lean']['ratio']:.3f}")
        lines.append(f"                    CPU: with {_fmt(s['cpu']['with_s'])} s, without "
                     f"{_fmt(s['cpu']['without_s'])} s: ratio {s['cpu']['ratio']:.3f} "
                     f"(lean {s['cpu']['lean_ratio']:.3f})")
    s = report.get("store_scale")
    if s:
        for label, part in [("", s), ("--cps-workers=2 ", s.get("workers_2")),
                            ("baseline ", s.get("baseline"))]:
            if not part:
                continue
            lines.append(f"store_scale         {label}{s['entries']} entries:")
            for name, what in [("flips", "flipping, cold cache"),
                               ("no_flips", "none flipping"),
                               ("warm_flips", "flipping, kept parse")]:
                r = part[name]
                lines.append(f"                      {what:<21} setup {_fmt(r['setup_s'])} s "
                             f"(cpu {_fmt(r['setup_cpu_s'])} s, surrogate "
                             f"{_fmt(r['surrogate_s'])} s), run {_fmt(r['wall_s'])} s (cpu "
                             f"{_fmt(r['cpu_s'])} s), rewritten {r['rewritten']}, "
                             f"{r['summary_lines']} summary lines")
        p = s["parts"]
        lines.append(f"                    one replay in-process, cpu: parse "
                     f"{_fmt(p['parse_cpu_s'])} s, replay {_fmt(p['replay_cpu_s'])} s = runs "
                     f"{_fmt(p['runs_cpu_s'])} s (components' steps "
                     f"{_fmt(p['steps_cpu_s'])} s, scheduler {_fmt(p['scheduler_cpu_s'])} s)"
                     f" + judging {_fmt(p['judge_cpu_s'])} s + the rest "
                     f"{_fmt(p['outside_runs_cpu_s'])} s")
        lines.append(f"                    one parse {_fmt(s['one_parse_s'])} s (cpu "
                     f"{_fmt(s['one_parse_cpu_s'])} s), kept parse "
                     f"{_fmt(s['kept_parse_s'])} s; {s['file_bytes']} bytes, libyaml "
                     f"{s['libyaml']}")
    s = report.get("scale")
    if s:
        for name, r in s["executors"].items():
            lines.append(f"scale               {name:<13} {r['runs_per_s']:.2f} full runs/s "
                         f"({s['configs']} runs in {r['wall_s']:.1f} s, in-process "
                         f"{r['inprocess_wall_s']:.1f} s: x{r['speedup']:.2f}), overhead "
                         f"{_fmt(r['overhead_s'])} s per task, same traces "
                         f"{r['same_traces']}")
        n = s["nightly"]
        lines.append(f"                    in-process run {_fmt(s['inprocess_s'])} s; "
                     f"`{n['command']}`: {n['full_runs']} full runs in {n['batches']} batches "
                     f"(largest {n['largest_batch']}), {n['measured_wall_s']:.0f} s measured "
                     f"on 1 worker")
        lines.append(f"                    PROJECTED nightly wall (not measured): "
                     f"{n['outside_full_runs_s']:.0f} s outside full runs, then "
                     + ", ".join(f"{w} workers {t:.0f} s"
                                 for w, t in n["projected_wall_s"].items())
                     + f" (at {_fmt(n['per_run_cost_s'])} s a run)")
        lines.append(f"                    PROJECTED with {n['paper_run_s']:g} s full runs "
                     f"(the paper's trace): " + ", ".join(
                         f"{w} workers {t:.0f} s"
                         for w, t in n["projected_wall_s_at_paper_run"].items()))
    s = report.get("thermal_condensation")
    if s:
        import thermal_condensation

        lines += thermal_condensation.summary_lines(s)
    for name, rows in report.get("profiles", {}).items():
        lines += ["", f"profile {name} (top by own time):"]
        lines += [f"    {r['tottime']:8.4f} s own {r['cumtime']:8.4f} s cum {r['calls']:>8} "
                  f"{r['function']}" for r in rows[:10]]
    lines += ["", f"total {report['total_seconds']:.1f} s; load average at end "
                  f"{report.get('load_average_at_end')}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="smaller samples (under two minutes on two cores)")
    parser.add_argument("--json", type=Path, metavar="PATH",
                        help="write the results as one JSON object to PATH")
    parser.add_argument("--only", nargs="+", choices=SECTIONS, metavar="SECTION",
                        help=f"run only these sections ({', '.join(SECTIONS)})")
    parser.add_argument("--profile", action="store_true",
                        help="add cProfile tables of the expensive steps")
    parser.add_argument("--store-baseline", type=Path, metavar="SRC",
                        help="store_scale also runs the plugin from the source tree SRC "
                             "(e.g. `git archive <rev> | tar -x -C SRC`), for a before/after")
    args = parser.parse_args(argv)
    report = run(args.quick, args.only, args.profile, args.store_baseline)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2, default=str) + "\n",
                             encoding="utf-8")
    print(summary(report))
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
