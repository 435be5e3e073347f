"""The paper's experiment, reproduced: a 200-run campaign on both controllers.

Run from the repository root::

    python example_project/experiment.py [--runs 200] [--out example_project/.cpsprop/experiment]

It runs ``pytest example_project --cps-campaign=RUNS`` (the plugin's campaign
mode: the search keeps going past the first violation and collects every
distinct violating configuration), prints the table next to the paper's, and
points at the margin-space figure the campaign wrote. Then it times one
full-model run and one surrogate run of the paper's configuration (20 m
cruise, 60-80 m deployment band, battery at the critical threshold) and
prints both next to the paper's 24.7 s and < 500 ms.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

PAPER = {"flawed": (200, 80), "patched": (200, 0)}
PHI = ("always((battery < battery_critical and altitude > 1.0) "
       "implies eventually[0:2](deployed > 0.5))")
PAPER_CONFIG = {"cruise_alt": 20.0, "min_deploy_alt": 60.0, "max_deploy_alt": 80.0,
                "battery_critical": 0.10, "battery_low": 0.15, "battery0": 0.102}


def campaign(runs: int, out: Path) -> dict:
    import shutil

    # A fresh store: the experiment measures the space, not what earlier runs found.
    shutil.rmtree(out / "store", ignore_errors=True)
    report = out / "report.json"
    cmd = [sys.executable, "-m", "pytest", str(HERE / "tests" / "test_parachute.py"), "-q",
           "-p", "no:cacheprovider",
           f"--cps-campaign={runs}", f"--cps-report={report}",
           f"--cps-artifacts={out / 'artifacts'}", f"--cps-store={out / 'store'}"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=False)
    return json.loads(report.read_text())


def uniform_rate(runs: int, seed: int = 0) -> tuple[int, int]:
    """Violations among uniformly drawn configurations of the flawed stack.

    The campaign's search is steered towards low robustness, so its rate says
    how well it finds violations; this rate says how large the failure region
    of the space is.
    """
    import random

    from drone.model import build_system
    from pytest_cpsprop import prepare

    harness = prepare(build_system(patched=False), PHI)
    rng = random.Random(seed)
    hits = sum(harness.judge(harness.system.space.sample(rng)).violated
               for _ in range(runs))
    return hits, runs


def timings(repeats: int = 3) -> tuple[float, float]:
    from drone.model import build_system
    from pytest_cpsprop import prepare

    harness = prepare(build_system(patched=False), PHI)

    def once(fidelity: str) -> float:
        started = time.perf_counter()
        harness.run(PAPER_CONFIG, fidelity, everything=True)
        return time.perf_counter() - started

    full = statistics.median(once("full") for _ in range(repeats))
    sur = statistics.median(once("surrogate") for _ in range(repeats))
    return full, sur


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--out", type=Path, default=HERE / ".cpsprop" / "experiment")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    doc = campaign(args.runs, args.out)

    print(f"\n{'':<22}{'ours':>24}{'paper':>24}")
    rows = {}
    for t in doc["tests"]:  # the two parachute tests, named after their controller
        key = "flawed" if "flawed" in t["nodeid"] else "patched"
        assert key not in rows, f"two tests map to {key!r}: {t['nodeid']}"
        rows[key] = t
    for key in ("flawed", "patched"):
        t = rows[key]
        c = t["campaign"]
        pruns, pviol = PAPER[key]
        ours = f"{c['violations']}/{c['runs']} = {c['rate']:.0%}"
        paper = f"{pviol}/{pruns} = {pviol / pruns:.0%}"
        print(f"{key + ' controller':<22}{ours:>24}{paper:>24}")
    distinct = rows["flawed"].get("distinct") or []
    confirmed = sum(d.get("full") == "confirmed" for d in distinct)
    print(f"flawed violations confirmed on the full PyBullet model: {confirmed}/{len(distinct)}")
    hits, n = uniform_rate(args.runs)
    print(f"uniform sampling of the same space (flawed): {hits}/{n} = {hits / n:.0%} violate")
    for key in ("flawed", "patched"):
        figures = [a for a in rows[key]["artifacts"] if a.endswith("margins.png")]
        if figures:
            print(f"margin-space figure ({key}): {figures[0]}")
    full, sur = timings()
    print(f"\none run of the paper's configuration ({PAPER_CONFIG['cruise_alt']:.0f} m, "
          f"band {PAPER_CONFIG['min_deploy_alt']:.0f}-{PAPER_CONFIG['max_deploy_alt']:.0f} m):")
    print(f"  full PyBullet model: {full:.3f} s   (paper: 24.7 s)")
    print(f"  surrogate (slice):   {sur * 1000:.1f} ms  (paper: < 500 ms)")
    print(f"  ratio full/surrogate: {full / sur:.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
