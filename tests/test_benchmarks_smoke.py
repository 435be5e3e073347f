"""``benchmarks/run.py --quick`` runs and writes a complete, sane JSON report.

Only the shape and the sanity of the figures are checked (types, positive
times, finite ratios, rates in [0, 1]); never a timing threshold: timings
depend on the machine, and the targets are reported, not tested.

The default run checks a cheap subset of the sections (``--quick --only``,
a few seconds); the whole ``--quick`` run (about 40 s for the agreement sample
and the plugin-overhead subprocesses, and about 100 s more for the ``scale``
section's workers, LocalCluster and nightly count: 96 s on 2 loaded cores) is
marked ``exhaustive``.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("surrogate_vs_full", "stl_eval", "time_to_confirmed_s", "search_vs_random",
            "agreement", "plugin_overhead", "transference", "worker_overhead", "store_scale",
            "scale", "thermal_condensation")
#: The default test's sections: a few seconds together, against about 40 s for
#: all of them (agreement and plugin_overhead are the costly ones).
CHEAP = ("surrogate_vs_full", "stl_eval", "time_to_confirmed_s", "thermal_condensation")


def positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and \
        math.isfinite(x) and x > 0


def finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def check_machine(m) -> None:
    assert isinstance(m["cores"], int) and m["cores"] >= 1
    assert m["python"].count(".") == 2
    for name in ("numpy", "hypothesis", "pybullet", "pytest"):
        assert isinstance(m["packages"][name], str), name
    # rtamt is optional (the extra `rtamt`, Python < 3.13)
    assert isinstance(m["packages"]["rtamt"], str) or m["packages"]["rtamt"] is None


def run_benchmark(tmp_path, *args: str) -> dict:
    """``benchmarks/run.py --quick --json PATH *args``: its report, after the
    checks that hold whatever the sections."""
    out = tmp_path / "bench.json"
    # cwd: a scratch directory, so Hypothesis's constants cache and any stray
    # file land in tmp_path and not in the repository.
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick",
                           "--json", str(out), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "surrogate_vs_full" in proc.stdout  # the readable summary
    report = json.loads(out.read_text(encoding="utf-8"))

    assert report["profile"] == "quick"
    check_machine(report["machine"])
    for name in SECTIONS:
        if name not in report:
            continue
        section = report[name]
        check_machine(section["machine"])
        assert "seeds" in section, name
        assert positive(section["section_seconds"]), name
    return report


def check_surrogate_vs_full(s) -> None:
    assert positive(s["surrogate_s"]) and positive(s["full_s"])
    assert positive(s["ratio"]) and math.isclose(s["ratio"], s["full_s"] / s["surrogate_s"])
    assert s["target"] == 200 and isinstance(s["target_met"], bool)
    assert s["configs"] >= 1 and len(s["runs"]) == s["configs"]
    b = s["back_to_back"]
    assert positive(b["surrogate_s"]) and math.isclose(b["ratio"], s["full_s"] / b["surrogate_s"])
    assert positive(s["stepped_s"])


def check_stl_eval(s) -> None:
    if "skipped" in s:  # no rtamt to compare with on this Python
        assert "rtamt" in s["skipped"]
        return
    assert positive(s["rtamt_s"]) and positive(s["fast_s"]) and positive(s["ratio"])
    assert finite(s["max_abs_diff"]) and s["max_abs_diff"] >= 0


def check_time_to_confirmed_s(s) -> None:
    assert len(s["seeds"]) >= 1 and len(s["runs"]) == len(s["seeds"])
    assert 0 <= s["confirmed"] <= len(s["runs"])
    assert s["median_s"] is None or positive(s["median_s"])
    assert all(positive(r["seconds"]) for r in s["runs"])
    assert s["target"] == 5 and isinstance(s["target_met"], bool)


def check_search_vs_random(s) -> None:
    assert len(s["seeds"]) >= 20
    for bug in ("parachute", "planted"):
        b = s[bug]
        assert positive(b["ratio"])
        for method in ("guided", "random"):
            m = b[method]
            assert len(m["examples"]) == len(s["seeds"])
            assert all(isinstance(k, int) and 1 <= k <= b["cap"] for k in m["examples"])
            assert 0 <= m["capped"] <= len(s["seeds"])
            assert 1 <= m["median"] <= b["cap"]
        assert math.isclose(b["ratio"], b["guided"]["median"] / b["random"]["median"])
    assert 0 < s["planted"]["failure_fraction"] < 0.01
    assert s["planted"]["target"] == 0.2


def check_agreement(s) -> None:
    assert isinstance(s["configs"], int) and isinstance(s["agree"], int)
    assert 0 <= s["agree"] <= s["configs"]
    assert s["configs"] + len(s["faults"]) >= 100
    assert 0.0 <= s["rate"] <= 1.0
    assert len(s["disagreements"]) == s["configs"] - s["agree"]


def check_plugin_overhead(s) -> None:
    assert positive(s["with_s"]) and positive(s["without_s"]) and positive(s["ratio"])
    assert s["tests"] == 200 and s["target"] == 1.05
    assert positive(s["cpu"]["ratio"]) and positive(s["cpu"]["lean_ratio"])


def check_transference(s) -> None:
    """The held-out margin sample: no configuration the plugin calls satisfied
    is violated by the full model, for either controller."""
    assert set(s["controllers"]) == {"flawed", "patched"}
    for name, c in s["controllers"].items():
        families = c["families"]
        assert set(families) == {"band_edges", "battery_threshold", "corners", "uniform"}
        assert c["configs"] > 10, name
        assert c["dangerous"] == 0, (name, families)
        assert all(v is None or 0 <= v <= 1 for v in c["escalated_share"].values())
    # the flawed controller's sample holds configurations the full model violates
    assert sum(f["full_violated"] for f in s["controllers"]["flawed"]["families"]
               .values()) > 0


def check_worker_overhead(s) -> None:
    assert s["configs"] >= 1 and len(s["runs"]) == s["configs"]
    assert positive(s["inprocess_s"]) and positive(s["worker_s"]) and positive(s["start_s"])
    assert math.isclose(s["ratio"], s["worker_s"] / s["inprocess_s"])
    assert s["same_traces"] is True   # isolation changes where a run runs, not what it gives


def check_store_scale(s) -> None:
    """A large store: every entry replayed, one summary line per status, the
    file rewritten when statuses flip and left alone when none does."""
    assert s["entries"] >= 1000 and positive(s["one_parse_s"])
    assert positive(s["one_parse_cpu_s"]) and positive(s["kept_parse_s"])
    for part in (s, s["workers_2"]):
        flips, steady, warm = part["flips"], part["no_flips"], part["warm_flips"]
        for run in (flips, steady, warm):
            for key in ("setup_s", "setup_cpu_s", "wall_s", "cpu_s", "surrogate_s"):
                assert positive(run[key]), key
            assert run["replays"] == s["entries"] and run["summary_lines"] == 1
        assert flips["rewritten"] is True and steady["rewritten"] is False
        assert warm["rewritten"] is True
    parts = s["parts"]
    assert parts["entries"] == s["entries"]
    assert 0 < parts["steps_cpu_s"] <= parts["runs_cpu_s"] <= parts["replay_cpu_s"]
    assert 0 < parts["judge_cpu_s"] and parts["outside_runs_cpu_s"] >= 0


def check_scale(s) -> None:
    assert set(s["executors"]) >= {"local_1", "local_2"}
    for name, r in s["executors"].items():
        assert positive(r["wall_s"]) and positive(r["runs_per_s"]), name
        assert r["same_traces"] is True, name   # where a run runs changes nothing
    n = s["nightly"]
    assert n["full_runs"] >= n["batches"] >= 1 and n["largest_batch"] >= 1
    assert set(n["projected_wall_s"]) == {"8", "64"}
    # a projection from the same batches: more workers never take longer
    assert n["projected_wall_s"]["64"] <= n["projected_wall_s"]["8"]


def check_thermal_condensation(s) -> None:
    assert s["full_nodes"] > s["kept_nodes"] >= 1
    assert s["eliminated_nodes"] == s["full_nodes"] - s["kept_nodes"]
    assert s["path"] == "exact" and s["terms"] == {"K": 2, "F": 2}
    for key in ("full_step_s", "condensed_step_s", "ratio", "offline_s", "step_s"):
        assert positive(s[key]), key
    assert s["ratio"] == pytest.approx(s["full_step_s"] / s["condensed_step_s"])
    assert s["target_met"] == (s["ratio"] >= s["target"])
    assert 0.0 <= s["max_abs_cell_temp_diff_K"] < 1.0   # K: the same physics, condensed


CHECKS = {name: globals()[f"check_{name}"] for name in SECTIONS}


def test_quick_benchmark_subset_writes_its_figures(tmp_path):
    report = run_benchmark(tmp_path, "--only", *CHEAP)
    assert report["command"].endswith("--only " + " ".join(CHEAP))
    # exactly the sections asked for, each complete and sane
    assert [name for name in SECTIONS if name in report] == list(CHEAP)
    for name in CHEAP:
        CHECKS[name](report[name])


@pytest.mark.exhaustive
def test_quick_benchmark_writes_every_figure(tmp_path):
    report = run_benchmark(tmp_path)
    for name in SECTIONS:
        assert name in report, name
        CHECKS[name](report[name])


def test_worker_threads_benchmark_prints_both_ways(tmp_path):
    """``benchmarks/worker_threads.py`` at a tiny size: it runs both pairs of
    workers and prints the two times and their ratio."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "worker_threads.py"),
                           "--size", "20", "--solves", "5", "--rounds", "1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    line = proc.stdout.strip().splitlines()[-1]
    assert "default threads" in line and "capped at" in line and "ratio" in line


def test_plugin_import_benchmark_compares_two_trees(tmp_path):
    """``benchmarks/plugin_import.py`` with this tree as both: it loads each
    tree's own plugin and prints both medians and their ratios."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "plugin_import.py"),
                           str(ROOT), "--rounds", "1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 3 and all("plugin load after pytest" in x for x in lines[:2])
    assert lines[2].startswith("here / src: load ")
