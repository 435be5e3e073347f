"""A large store replayed on the executor's worker processes (``--cps-workers``).

The surrogate runs are made ahead in groups (``Harness.prefetch_all``), the
judging stays in the pytest process in store order: the replays, their
statuses, the failing configuration and its verdict are the serial ones,
and a run that faults or kills its worker is made in-process, so it ends as
it would have without workers.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import random
import sys
from pathlib import Path

import pytest
import yaml
from toy_plant import Controller, tank_system

from pytest_cpsprop import executor as executor_module
from pytest_cpsprop import harness as harness_module
from pytest_cpsprop.errors import SimulationError
from pytest_cpsprop.executor import LocalWorkers, session_cores
from pytest_cpsprop.harness import BATCH_PROBE, Harness
from pytest_cpsprop.replay import replay
from pytest_cpsprop.store import VERSION, file_name, new_entry

PROP = "always(level < 10.0)"


def entries(n, seed=7):
    rng = random.Random(seed)
    return [new_entry(PROP, {"level0": rng.uniform(0, 5), "setpoint": rng.uniform(7, 9.5),
                             "gain": rng.uniform(0.1, 2), "alarm_level": 9.0,
                             "patched": False}, "confirmed") for _ in range(n)]


def untimed(found):
    """What a replay decided, without the moments it happened."""
    return ([(r.key, r.status, r.robustness, r.previous) for r in found.replays],
            [{k: v for k, v in u.items() if k != "status_changed"} for u in found.updates],
            found.failing, found.verdict, found.problems)


class ExitsInAWorker(Controller):
    """A controller that kills its process on some configurations, but only in
    a worker process (the pytest process would die with it)."""

    def reset(self, config):
        if multiprocessing.parent_process() is not None and config["setpoint"] > 9.0:
            os._exit(3)
        return super().reset(config)


class RaisesOnSome(Controller):
    def reset(self, config):
        if 8.5 < config["setpoint"] < 8.6:
            raise RuntimeError("controller refused the setpoint")
        return super().reset(config)


@pytest.fixture(params=[(2, 2), (1, 2)], ids=["two-workers", "default-worker-spare-core"])
def workers(monkeypatch, request):
    """Two worker processes, or the default single one (the full model's)
    where the pytest process has a second core for it."""
    monkeypatch.setattr(harness_module, "GROUPS_PAY_SECONDS", 0.0)   # 40 runs pay
    width, cores = request.param
    executor = LocalWorkers(width, cores=cores)
    assert executor.shares_replays
    yield executor
    executor.close()


def serial_and_grouped(system, executor):
    """Two harnesses of ``system``: one in-process, one with worker processes."""
    return Harness(system, PROP), Harness(system, PROP, executor=executor)


def test_replays_made_on_two_workers_are_the_serial_replays(workers):
    stored = entries(40)
    serial, grouped = serial_and_grouped(tank_system(patched=False), workers)
    expected, got = replay(serial, stored, "t::a"), replay(grouped, stored, "t::a")
    assert untimed(got) == untimed(expected)
    statuses = {r.status for r in got.replays}
    assert statuses == {"still_failing", "fixed"}   # both verdicts occur
    assert got.failing is not None
    # the probe, this process's third of the rest, and the first run of each of
    # the workers' groups again (checked); the workers made the others
    assert grouped._stepped[0] == here(40, workers.width)
    assert serial._stepped[0] == 40


def here(n, width):
    """The runs a grouped replay of ``n`` entries makes in this process: the
    probe, its own share of the rest, and the first run of each of the
    workers' groups again."""
    return BATCH_PROBE + (n - BATCH_PROBE) // (width + 1) + groups(n, width)


def groups(n, width):
    """The groups ``prefetch_all`` makes of the replays of ``n`` entries."""
    rest = n - BATCH_PROBE
    todo = rest - rest // (width + 1)
    return math.ceil(todo / math.ceil(todo / (width * harness_module.GROUPS_PER_WORKER)))


class OffInAWorker(Controller):
    """A controller whose runs depend on the process: state outside the
    component, which no run may have."""

    def step(self, t, bus):
        out = super().step(t, bus)
        if multiprocessing.parent_process() is not None:
            out["inflow"] *= 1.01
        return out


def test_a_surrogate_that_runs_differently_on_a_worker_is_replayed_here_only(workers):
    stored = entries(40)
    system = tank_system(patched=False, controller=OffInAWorker)
    serial, grouped = serial_and_grouped(system, workers)
    assert untimed(replay(grouped, stored, "t::f")) == untimed(replay(serial, stored, "t::f"))
    assert grouped._stepped[0] == 40   # all made here (the compared one answers too)
    [note] = workers.notes
    assert "replayed in the pytest process only" in note and "'level'" in note


def test_a_stored_missed_violation_gets_a_worker_between_the_groups(workers):
    # its full run waits for a worker process that a group of replays holds
    stored = entries(40)
    for i in (12, 30):
        stored[i] = {**stored[i], "kind": "missed"}
    serial, grouped = serial_and_grouped(tank_system(patched=False), workers)
    expected, got = replay(serial, stored, "t::e"), replay(grouped, stored, "t::e")
    assert untimed(got) == untimed(expected)
    assert grouped.full_runs == serial.full_runs >= 2
    assert grouped._stepped[0] == here(38, workers.width)


def test_a_run_that_kills_its_worker_is_made_in_process(workers):
    stored = entries(40)
    system = tank_system(patched=False, controller=ExitsInAWorker)
    serial, grouped = serial_and_grouped(system, workers)
    assert untimed(replay(grouped, stored, "t::b")) == untimed(replay(serial, stored, "t::b"))
    # the dead groups' runs were made here too (with one worker, every group
    # holds a run that kills it, so all of them)
    assert here(40, workers.width) < grouped._stepped[0] <= 40


def test_a_fault_on_a_worker_is_raised_as_the_serial_replay_raises_it(workers):
    stored = entries(40, seed=3)
    assert any(8.5 < e["config"]["setpoint"] < 8.6 for e in stored[BATCH_PROBE:])
    system = tank_system(patched=False, controller=RaisesOnSome)
    serial, grouped = serial_and_grouped(system, workers)
    with pytest.raises(SimulationError) as one:
        replay(serial, stored, "t::c")
    with pytest.raises(SimulationError) as other:
        replay(grouped, stored, "t::c")
    assert str(other.value) == str(one.value) and "refused the setpoint" in str(one.value)
    assert other.value.config == one.value.config


@pytest.mark.parametrize("width, cores, pays", [(2, 2, 2.0), (1, 1, 0.0)],
                         ids=["small", "one-worker-one-core"])
def test_a_small_store_or_a_worker_without_a_core_replays_in_process(monkeypatch, width,
                                                                     cores, pays):
    # 40 toy runs are far below GROUPS_PAY_SECONDS; the default single worker
    # process is the full model's, and with no second core for it a replay
    # is not shared with it
    monkeypatch.setattr(harness_module, "GROUPS_PAY_SECONDS", pays)
    executor = LocalWorkers(width, cores=cores)
    try:
        h = Harness(tank_system(patched=False), PROP, executor=executor)
        replay(h, entries(40), "t::d")
        assert h._stepped[0] == 40
        assert all(w._process is None for w in executor._workers)   # none started
    finally:
        executor.close()


@pytest.mark.parametrize("cpus, xdist, cores", [(2, None, 2), (2, "2", 1), (8, "3", 2),
                                                (1, None, 1), (4, "junk", 4)])
def test_a_session_counts_its_share_of_the_cores(monkeypatch, cpus, xdist, cores):
    monkeypatch.setattr(executor_module.os, "sched_getaffinity", lambda pid: set(range(cpus)),
                        raising=False)
    monkeypatch.delenv("PYTEST_XDIST_WORKER_COUNT", raising=False)
    if xdist is not None:
        monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", xdist)
    assert session_cores() == cores
    assert LocalWorkers(1).shares_replays == (cores >= 2)
    assert LocalWorkers(2).shares_replays


TEST = """
import pytest
@pytest.mark.stl("always(level < 10.0)", system="tank", max_examples=10)
def test_tank():
    pass
"""


def test_a_session_on_two_workers_replays_and_stores_as_one_worker_does(toy, monkeypatch):
    monkeypatch.setattr(harness_module, "GROUPS_PAY_SECONDS", 0.0)
    toy.makepyfile(test_w=TEST)
    nodeid = "test_w.py::test_tank"
    path = toy.path / ".cpsprop" / "store" / file_name(nodeid)
    path.parent.mkdir(parents=True)
    text = yaml.safe_dump({"version": VERSION, "nodeid": nodeid, "entries": entries(30)},
                          sort_keys=False)
    out = {}
    for workers in ("1", "2"):
        path.write_text(text)
        result = toy.runpytest("--cps-report=r.json", "-p", "no:randomly",
                               f"--cps-workers={workers}")
        result.assert_outcomes(failed=1)   # a stored counterexample still fails
        [t] = json.loads((toy.path / "r.json").read_text())["tests"]
        stored = yaml.safe_load(path.read_text())["entries"]
        out[workers] = ([(r["key"], r["status"], r["robustness"]) for r in t["replays"]],
                        t["counterexample"], t["full"]["verdict"],
                        [(e["key"], e["status"]) for e in stored])
    assert out["1"] == out["2"]
    assert {s for _, s, _ in out["2"][0]} == {"still_failing", "fixed"}


def test_the_example_drone_replays_the_same_shared_with_its_default_worker(monkeypatch):
    # a real surrogate (stand-ins, a mode machine reduced by the slice, skipping
    # ahead): made on the full model's worker process, its runs must be the
    # pytest process's, or the spot checks would stop the groups with a note
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "example_project"))
    from drone.model import build_system

    prop = ("always((battery < battery_critical and altitude > 1.0) "
            "implies eventually[0:2](deployed > 0.5))")
    monkeypatch.setattr(harness_module, "GROUPS_PAY_SECONDS", 0.0)
    system = build_system(patched=False)
    rng = random.Random(5)
    stored = [new_entry(prop, system.space.sample(rng), "confirmed") for _ in range(40)]
    executor = LocalWorkers(1, cores=2)
    try:
        serial = Harness(system, prop)
        shared = Harness(build_system(patched=False), prop, executor=executor)
        expected, got = replay(serial, stored, "t::drone"), replay(shared, stored, "t::drone")
        assert untimed(got) == untimed(expected)
        assert {r.status for r in got.replays} == {"still_failing", "fixed"}
        assert executor.notes == []                  # every spot check held
        assert shared._stepped[0] == here(40, 1)     # the worker made the rest
    finally:
        executor.close()
