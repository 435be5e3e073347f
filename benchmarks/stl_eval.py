"""Benchmark: rtamt against the numpy engine of pytest_cpsprop.stl.

Usage::

    python benchmarks/stl_eval.py [--json PATH] [--sizes 1000 10000 100000]

For each property and trace length it times both backends in the same run
(median of a few repeats; rtamt gets fewer repeats on long traces because it
is slow), and reports the ratio rtamt/numpy and the largest absolute
difference between the two robustness signals.  ``measure()`` is the
parachute-property measurement for ``benchmarks/run.py``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pytest_cpsprop import stl

PERIOD = 0.01  # 100 Hz: eventually[0:2] spans 201 samples

PARACHUTE = ("always((battery < low_battery and altitude > 1.0) "
             "implies eventually[0:2] (deployed > 0.5))")
NESTED = "always[0:10](eventually[0:2](x > 0) and historically[0:1](y < 3))"


def parachute_trace(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """A descent: battery drains, the parachute deploys a random delay after
    the battery goes low (sometimes too late), altitude falls to zero."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * PERIOD
    span = max(t[-1], PERIOD)
    battery = 1.0 - t / span + rng.normal(0, 0.01, n)
    low = np.full(n, 0.3)
    altitude = np.maximum(0.0, 100.0 * (1 - t / span)) + rng.normal(0, 0.1, n)
    went_low = np.argmax(battery < 0.3) if (battery < 0.3).any() else n
    deploy_at = went_low + int(rng.integers(0, 300))
    deployed = (np.arange(n) >= deploy_at).astype(float)
    return {"battery": battery, "low_battery": low, "altitude": altitude, "deployed": deployed}


def nested_trace(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"x": np.sin(np.arange(n) * 0.05) + rng.normal(0, 0.3, n),
            "y": 2.5 + rng.normal(0, 0.4, n)}


def _median_time(fn, repeats: int) -> tuple[float, np.ndarray]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def compare(text: str, trace: dict, repeats: int, rtamt_repeats: int | None = None) -> dict:
    """Time both backends on one trace (compilation excluded: it happens
    once per property and period, not per trace)."""
    prop = stl.parse(text)
    fast = prop.compile(PERIOD, backend="numpy")
    slow = prop.compile(PERIOD, backend="rtamt")
    fast.robustness(trace)  # warm-up: imports, first-call costs
    fast_s, fast_rob = _median_time(lambda: fast.robustness(trace), repeats)
    rtamt_s, rtamt_rob = _median_time(lambda: slow.robustness(trace), rtamt_repeats or repeats)
    return {
        "rtamt_s": rtamt_s,
        "fast_s": fast_s,
        "ratio": rtamt_s / fast_s,
        "max_abs_diff": float(np.max(np.abs(fast_rob - rtamt_rob))),
    }


def _rtamt_repeats(n_samples: int, repeats: int) -> int:
    # rtamt needs seconds per 10^5-sample trace; cap its repeats there.
    return repeats if n_samples < 50_000 else min(repeats, 2)


def measure(n_samples: int, repeats: int) -> dict:
    """rtamt vs numpy on the parachute property: ``{"rtamt_s", "fast_s",
    "ratio", "max_abs_diff"}`` (seconds are medians over the repeats)."""
    return compare(PARACHUTE, parachute_trace(n_samples), repeats,
                   _rtamt_repeats(n_samples, repeats))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the results as JSON here")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)

    cases = [("parachute", PARACHUTE, parachute_trace), ("nested", NESTED, nested_trace)]
    rows = []
    print(f"period {PERIOD} s; medians of {args.repeats} repeats "
          f"(rtamt: at most 2 from 50000 samples)")
    print(f"{'property':<10} {'samples':>8} {'rtamt [s]':>11} {'numpy [s]':>11} "
          f"{'ratio':>9} {'max |diff|':>11}")
    for name, text, make in cases:
        for n in args.sizes:
            row = compare(text, make(n), args.repeats, _rtamt_repeats(n, args.repeats))
            row.update(property=name, text=text, samples=n, period=PERIOD)
            rows.append(row)
            print(f"{name:<10} {n:>8} {row['rtamt_s']:>11.5f} {row['fast_s']:>11.6f} "
                  f"{row['ratio']:>8.0f}x {row['max_abs_diff']:>11.3g}")
    if args.json:
        args.json.write_text(json.dumps({"period": PERIOD, "results": rows}, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
