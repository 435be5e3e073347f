"""Side files merged back, and stores of thousands of entries.

A side file (``<name>.recovered.yaml``) holds what was found while the main
file was unreadable; once the main file is readable again it is merged, once
and whole, and removed only after the merged file is on disk. A store of many
entries is parsed once per session and written once, with a summary line per
status rather than per entry.
"""

import json
import random

import pytest
import yaml

from pytest_cpsprop import store as store_module
from pytest_cpsprop.store import VERSION, Store, file_name, new_entry

PROP = "always(level < 10.0)"
TEST = """
import pytest
@pytest.mark.stl("always(level < 10.0)", system="{system}", max_examples=20)
def test_tank():
    pass
"""
NODEID = "test_big_store.py::test_tank"
FAILS = {"level0": 0.0, "setpoint": 9.0, "gain": 1.0, "alarm_level": 9.0, "patched": False}
ALSO = {"level0": 1.0, "setpoint": 9.4, "gain": 1.5, "alarm_level": 9.0, "patched": False}


def write(path, entries):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"version": VERSION, "nodeid": NODEID, "entries": entries},
                                   sort_keys=False))


def project(toy, system="patched_tank"):
    toy.makepyfile(test_big_store=TEST.format(system=system))
    return toy.path / ".cpsprop" / "store" / file_name(NODEID)


def test_a_side_file_is_merged_once_whole_main_copy_winning_then_removed(toy):
    main = project(toy)
    mine = new_entry(PROP, FAILS, "confirmed", surrogate=-0.1, full="confirmed",
                     full_robustness=-0.1)
    mine["found"] = "2026-01-01T00:00:00+00:00"
    theirs = dict(new_entry(PROP, FAILS, "surrogate_only"), found="2026-02-02T00:00:00+00:00")
    other = new_entry(PROP, ALSO, "mismatch", surrogate=-0.2, full="not_reproduced")
    write(main, [mine])
    side = main.with_name(main.stem + ".recovered.yaml")
    write(side, [theirs, other])

    result = toy.runpytest("--cps-report=r.json", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines([
        f"note: store: merged 1 entry of side file {side.name} into {main} (1 already "
        f"there by key: kept {main.name}'s copy); side file removed"])
    assert not side.exists()
    entries = yaml.safe_load(main.read_text())["entries"]
    assert [e["key"] for e in entries] == [mine["key"], other["key"]]   # no duplicate
    first, second = entries
    assert first["kind"] == "confirmed" and first["found"] == mine["found"]   # main's copy
    assert second["kind"] == "mismatch" and second["found"] == other["found"]  # whole
    assert second["full_verdict"] == "not_reproduced"
    assert {e["status"] for e in entries} == {"fixed"}      # the replays' updates applied
    replays = json.loads((toy.path / "r.json").read_text())["tests"][0]["replays"]
    assert sorted(r["key"] for r in replays) == sorted([mine["key"], other["key"]])

    # Merged once: the next run has no news, so the file is not rewritten.
    text = main.read_text()
    result = toy.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)
    assert "note: store: merged" not in result.stdout.str()
    assert main.read_text() == text


def test_an_unreadable_side_file_is_never_removed(toy):
    main = project(toy)
    write(main, [new_entry(PROP, FAILS, "confirmed")])
    side = main.with_name(main.stem + ".recovered.yaml")
    side.write_text("{not: [valid\n")
    good = main.with_name(main.stem + ".recovered-2.yaml")
    write(good, [new_entry(PROP, ALSO, "confirmed")])
    result = toy.runpytest("-p", "no:cacheprovider", "-W",
                           "default::pytest_cpsprop.CpspropWarning")
    result.assert_outcomes(passed=1)
    assert side.read_text() == "{not: [valid\n"
    assert not good.exists()                    # the readable one was merged
    assert len(yaml.safe_load(main.read_text())["entries"]) == 2
    result.stdout.fnmatch_lines([f"*side file {side} not merged into {main.name}, as it is "
                                 f"not wholly readable; left in place, byte for byte*"])


def test_a_side_file_stays_until_the_merged_file_is_written(tmp_path, monkeypatch):
    store = Store(tmp_path)
    main = store.path_for(NODEID)
    write(main, [new_entry(PROP, FAILS, "confirmed")])
    side = main.with_name(main.stem + ".recovered.yaml")
    write(side, [new_entry(PROP, FAILS, "confirmed"), new_entry(PROP, ALSO, "confirmed")])
    before = main.read_text()

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(store_module.os, "replace", full_disk)
    loaded = store.load(NODEID)
    assert side.exists() and main.read_text() == before
    assert "could not be merged" in loaded.notes[0] and "both are read" in loaded.notes[0]
    assert len(loaded.entries) == 2           # each key once, though both files hold FAILS
    assert not list(tmp_path.glob("*.tmp"))


def many(n, seed=0):
    rng = random.Random(seed)
    return [new_entry(PROP, {"level0": rng.uniform(0, 5), "setpoint": rng.uniform(0, 9.5),
                             "gain": rng.uniform(0.1, 2), "alarm_level": rng.uniform(5, 12),
                             "patched": False}, "confirmed") for _ in range(n)]


def test_a_large_store_is_parsed_once_written_once_and_summarised_per_status(
        toy, monkeypatch):
    main = project(toy)
    write(main, many(60))
    reads, writes = [], []
    real_read, real_write = store_module._read, store_module._atomic_write
    monkeypatch.setattr(store_module, "_read",
                        lambda p, c=None: (reads.append(p), real_read(p, c))[1])
    monkeypatch.setattr(store_module, "_atomic_write",
                        lambda p, d: (writes.append(p), real_write(p, d))[1])
    result = toy.runpytest("--cps-report=r.json", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)
    assert reads == [main]                     # one parse, though read three times
    assert writes == [main]                    # 60 status flips, one write
    lines = [ln for ln in result.stdout.lines if ln.startswith("replayed stored")]
    assert len(lines) == 1, lines
    result.stdout.fnmatch_lines(["replayed stored *, *, * and 57 more (60 entries) of "
                                 "test_big_store.py::test_tank: fixed"])
    replays = json.loads((toy.path / "r.json").read_text())["tests"][0]["replays"]
    assert len(replays) == 60 and {r["status"] for r in replays} == {"fixed"}
    assert {e["status"] for e in yaml.safe_load(main.read_text())["entries"]} == {"fixed"}


def test_a_still_failing_replay_lists_statuses_apart_in_the_failure(toy):
    main = project(toy, system="tank")
    write(main, [new_entry(PROP, FAILS, "confirmed"), *many(5, seed=1)])
    result = toy.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    key = new_entry(PROP, FAILS, "confirmed")["key"]
    # a line per status wherever the failure is printed (how often depends on
    # pytest: under CI=true its short summary repeats the whole message)
    lines = [ln for ln in result.stdout.lines if ln.startswith("  replayed stored")]
    assert set(lines) == {next(ln for ln in lines if ln.endswith("(5 entries): fixed")),
                          f"  replayed stored {key}: still_failing"}


@pytest.mark.parametrize("changed", [False, True])
def test_record_rewrites_a_file_only_when_it_changes(tmp_path, changed):
    store = Store(tmp_path)
    entry = new_entry(PROP, FAILS, "confirmed")
    path, _ = store.record(NODEID, [entry])
    stamp = path.stat().st_mtime_ns, path.stat().st_ino
    update = {"key": entry["key"], "property": PROP, "config": entry["config"],
              "status": "fixed" if changed else "failing"}
    Store(tmp_path).record(NODEID, [update])    # a fresh session: reads from disk
    assert ((path.stat().st_mtime_ns, path.stat().st_ino) != stamp) is changed


def test_notes_of_a_check_reach_the_controller_on_the_teardown_report(tmp_path):
    """Under xdist the worker's notes (a side file merged, say) travel on the
    teardown report, as the result does, to the controller's summary."""
    from pytest_cpsprop.options import Settings
    from pytest_cpsprop.results import CpsResult
    from pytest_cpsprop.session import RunState, record_result

    state = RunState(settings=Settings(store=tmp_path), is_worker=False)
    result = CpsResult(nodeid=NODEID, formula=PROP, seed=0, profile="pr")
    record_result(state, {"result": result.to_dict(), "entries": [], "margins": {},
                          "notes": ["store: merged 1 entry of side file x into y"]})
    assert state.notes == {"store: merged 1 entry of side file x into y"}
    assert [r.nodeid for r in state.results] == [NODEID]
