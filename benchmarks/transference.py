"""Do the plugin's final verdicts hold at the margins? A held-out sample.

For each controller (flawed, patched), the plugin first checks the
parachute property as a nightly marked test would (``pytest_cpsprop.check``
with an empty store and a conformance sample of 20, as ``--cps-full`` runs
it), which teaches it the surrogate's transference margin δ and the margin of
the emergency controller's guard (``band_margin``). Then every
configuration of a held-out sample is decided with that policy
(``pytest_cpsprop.decide``) and judged on the full PyBullet model. A
*dangerous* configuration is one the policy calls satisfied while the full
model violates it: the count must be 0.

The held-out sample is drawn here, with its own seed, and none of it comes
from the plugin's own samples:

* ``band_edges``: critical battery early in the patrol, the cruise altitude
  put at a deployment-band edge (found by bisection on the surrogate's
  verdict of the flawed controller) and moved off it by 0.3 mm to 3 cm;
* ``battery_threshold``: the initial charge bisected (on the surrogate) to
  where the battery turns critical at the end of the mission, and moved off
  that point by 1e-5 and 1e-4 of the charge;
* ``corners``: the cruise altitude exactly on an edge of the band;
* ``uniform``: uniform configurations, for comparison.

Run: ``python benchmarks/transference.py [--quick] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "example_project"))

PHI = ("always((battery < battery_critical and altitude > 1.0) "
       "implies eventually[0:2](deployed > 0.5))")
SEED = 4242
SIZES = {"full": {"edges": 8, "battery": 6, "uniform": 20},
         "quick": {"edges": 2, "battery": 2, "uniform": 4}}
EDGE_OFFSETS = (-0.03, -0.003, -0.0003, 0.0003, 0.003, 0.03)   # m
CHARGE_OFFSETS = (-1e-4, -1e-5, 1e-5, 1e-4)
CONFORMANCE = 20     # the nightly sample that teaches the margins (cps_conformance)


def bisect(lo: float, hi: float, flips: Callable[[float], bool], steps: int = 30) -> float:
    """The point in [lo, hi] where ``flips`` changes (``flips(lo) != flips(hi)``)."""
    a = flips(lo)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if flips(mid) == a:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def held_out(space: Any, judge: Callable[[dict[str, Any]], bool],
             size: dict[str, int]) -> dict[str, list[dict[str, Any]]]:
    """The held-out configurations, by family; ``judge`` says whether the
    flawed surrogate violates a configuration (for the bisections)."""
    rng = random.Random(SEED)
    out: dict[str, list[dict[str, Any]]] = {"band_edges": [], "battery_threshold": [],
                                           "corners": [], "uniform": []}
    for i in range(size["edges"]):
        c = space.sample(rng)
        c.update(min_deploy_alt=15.0 + 5 * i, max_deploy_alt=45.0 + 5 * i,
                 battery0=c["battery_critical"] + 0.002, start_airborne=True)
        edge = c["min_deploy_alt"] if i % 2 == 0 else c["max_deploy_alt"]

        def flips(alt: float, c: dict[str, Any] = c) -> bool:
            return judge(space.adapt({**c, "cruise_alt": alt, "patched": False}))

        found = bisect(edge - 2.0, edge + 2.0, flips)
        out["band_edges"] += [space.adapt({**c, "cruise_alt": found + d})
                              for d in EDGE_OFFSETS]
        out["corners"].append(space.adapt({**c, "cruise_alt": edge}))
    for _ in range(size["battery"]):
        c = space.sample(rng)
        # the paper's case: cruising below the band, so the gate decides
        c.update(cruise_alt=20.0, min_deploy_alt=40.0, max_deploy_alt=60.0,
                 start_airborne=True)
        low = c["battery_critical"] + 0.0005

        def critical(b0: float, c: dict[str, Any] = c) -> bool:
            return judge(space.adapt({**c, "battery0": b0, "patched": False}))

        if not critical(low) or critical(0.16):
            continue   # no threshold inside the range for this draw
        found = bisect(low, 0.16, critical)
        out["battery_threshold"] += [space.adapt({**c, "battery0": found + d})
                                     for d in CHARGE_OFFSETS]
    out["uniform"] = [space.sample(rng) for _ in range(size["uniform"])]
    return out


def learned_margins(system: Any, store: Path, nodeid: str) -> dict[str, Any]:
    """What a marked test teaches the plugin: check, then read the store."""
    import yaml

    from pytest_cpsprop import check
    from pytest_cpsprop.store import Store

    started = time.perf_counter()
    result = check(system, PHI, max_examples=300, store=store, nodeid=nodeid,
                   conformance=CONFORMANCE)
    seconds = time.perf_counter() - started
    path = Store(store).path_for(nodeid)
    doc = yaml.safe_load(path.read_text()) if path.exists() else {}
    return {"stored": (doc.get("transference") or {}).get(PHI, {}),
            "kind": str(result.outcome), "seconds": seconds,
            "transference": result.transference, "agreement": result.agreement}


def run(profile: str) -> dict[str, Any]:
    from drone.model import build_system
    from pytest_cpsprop import decide, prepare
    from pytest_cpsprop.transference import Margin

    size = SIZES[profile]
    flawed_surrogate = prepare(build_system(patched=False), PHI)
    space = flawed_surrogate.system.space
    families = held_out(space, lambda c: flawed_surrogate.judge(c).violated, size)
    report: dict[str, Any] = {"seed": SEED, "profile": profile, "controllers": {}}
    with tempfile.TemporaryDirectory(prefix="cpsprop-transference-") as tmp:
        for patched in (False, True):
            name = "patched" if patched else "flawed"
            system = build_system(patched=patched)
            learned = learned_margins(system, Path(tmp) / name, f"transference::{name}")
            stored = learned["stored"]
            margin = Margin.from_dict(stored)
            guards = {g: Margin.from_dict(m).delta
                      for g, m in (stored.get("guards") or {}).items()}
            full = prepare(system, PHI)
            rows: dict[str, Any] = {}
            for family, configs in families.items():
                counts = {"configs": 0, "dangerous": 0, "escalated": 0,
                          "could_disagree": 0, "full_violated": 0}
                for c in configs:
                    c = {**c, "patched": patched}
                    d = decide(system, PHI, c, margin=margin.delta, guard_margins=guards)
                    truth = full.judge(c, "full").violated
                    counts["configs"] += 1
                    counts["escalated"] += d.escalated is not None
                    counts["full_violated"] += truth
                    counts["could_disagree"] += d.surrogate.violated != truth
                    counts["dangerous"] += d.final == "satisfied" and truth
                rows[family] = counts
            report["controllers"][name] = {
                "learned": {"delta": margin.delta if margin.pairs >= 3 else None,
                            "pairs": margin.pairs, "max_error": margin.max_error,
                            "guards": guards,
                            "nightly_adversarial": (learned["agreement"] or {}).get(
                                "adversarial"),
                            "check_kind": learned["kind"],
                            "check_seconds": learned["seconds"],
                            "check_full_runs": (learned["transference"] or {}).get(
                                "escalated")},
                "families": rows,
                "dangerous": sum(r["dangerous"] for r in rows.values()),
            }
    return report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a small sample")
    parser.add_argument("--json", type=Path, help="write the report here")
    args = parser.parse_args()
    started = time.perf_counter()
    report = run("quick" if args.quick else "full")
    report["seconds"] = time.perf_counter() - started
    text = json.dumps(report, indent=2, default=str)
    if args.json:
        args.json.write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
