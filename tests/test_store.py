"""The counterexample store: written, replayed, reported fixed, robust to damage."""

import contextlib
import json

import yaml
from spawned import run_concurrently

from pytest_cpsprop.store import VERSION, Store, file_name, new_entry

FLAWED = """
import pytest
@pytest.mark.stl("always(level < 10.0)", system="{system}", max_examples=300)
def test_tank():
    pass
"""


def store_files(toy):
    return sorted((toy.path / ".cpsprop" / "store").glob("*.yaml"))


def test_confirmed_counterexample_is_stored_then_replayed_then_reported_fixed(toy):
    toy.makepyfile(FLAWED.format(system="tank"))
    toy.runpytest().assert_outcomes(failed=1)
    [path] = store_files(toy)
    doc = yaml.safe_load(path.read_text())
    assert doc["version"] == VERSION and doc["nodeid"].endswith("::test_tank")
    [entry] = doc["entries"]
    assert entry["kind"] == "confirmed" and entry["status"] == "failing"
    assert entry["full_verdict"] == "confirmed"
    assert entry["config"]["setpoint"] > 8.0

    # Second run: the stored counterexample is replayed first and still fails.
    result = toy.runpytest("--cps-report=r2.json")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines([f"*replayed stored {entry['key']}: still_failing*"])
    t = json.loads((toy.path / "r2.json").read_text())["tests"][0]
    assert t["replays"][0]["status"] == "still_failing"
    assert t["examples"] == 0  # no search needed: the regression was caught by replay

    # The controller is patched: the entry is reported fixed and kept.
    toy.makepyfile(FLAWED.format(system="patched_tank"))
    result = toy.runpytest("--cps-report=r3.json")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines([f"replayed stored {entry['key']} of *::test_tank: fixed"])
    t = json.loads((toy.path / "r3.json").read_text())["tests"][0]
    assert [r["status"] for r in t["replays"]] == ["fixed"]
    doc = yaml.safe_load(path.read_text())
    assert [e["status"] for e in doc["entries"]] == ["fixed"]
    assert doc["entries"][0]["key"] == entry["key"]


def test_fixed_entry_that_fails_again_is_a_regression(toy):
    toy.makepyfile(FLAWED.format(system="tank"))
    toy.runpytest()
    toy.makepyfile(FLAWED.format(system="patched_tank"))
    toy.runpytest().assert_outcomes(passed=1)
    toy.makepyfile(FLAWED.format(system="tank"))
    result = toy.runpytest()
    result.stdout.fnmatch_lines(["*replayed stored *: regressed*"])


def test_corrupt_store_file_is_named_left_in_place_and_the_run_goes_on(toy):
    toy.makepyfile(FLAWED.format(system="patched_tank"))
    store = toy.path / ".cpsprop" / "store"
    store.mkdir(parents=True)
    nodeid = "test_corrupt_store_file_is_named_left_in_place_and_the_run_goes_on.py::test_tank"
    bad = store / file_name(nodeid)
    bad.write_text("version: 1\nentries: [unclosed\n")
    result = toy.runpytest("-W", "default")
    result.assert_outcomes(passed=1, warnings=1)
    result.stdout.fnmatch_lines([f"*{bad.name}: not a readable store file*left in place*"])
    assert bad.read_text() == "version: 1\nentries: [unclosed\n"


def test_valid_entries_of_a_hand_edited_file_are_still_replayed(toy):
    toy.makepyfile(FLAWED.format(system="tank"))
    toy.runpytest()
    [path] = store_files(toy)
    doc = yaml.safe_load(path.read_text())
    doc["entries"].append({"key": "broken", "property": 42})
    path.write_text(yaml.safe_dump(doc))
    result = toy.runpytest("-W", "default")
    result.assert_outcomes(failed=1, warnings=1)
    result.stdout.fnmatch_lines(["*entry 2 ignored*", "*replayed stored *: still_failing*"])


def test_other_store_versions_are_refused_not_misread(tmp_path):
    store = Store(tmp_path)
    path = store.path_for("t.py::test_x")
    path.write_text(yaml.safe_dump({"version": 99, "entries": []}))
    loaded = store.load("t.py::test_x")
    assert loaded.entries == []
    assert "version 99 is not supported" in loaded.problems[0]


def test_file_names_from_test_ids_cannot_escape_the_store(tmp_path):
    store = Store(tmp_path / "store")
    for nodeid in ["../../etc/passwd", "a/b/../../c.py::test[..]", "/abs/x.py::t", "..", ""]:
        path = store.path_for(nodeid)
        assert path.parent == (tmp_path / "store").resolve()
        assert "/" not in path.name and not path.name.startswith(".")


def _writer(root, nodeid, i):
    Store(root).record(nodeid, [new_entry("always(x < 1)", {"i": i}, "confirmed")])


def test_concurrent_writers_keep_every_entry(tmp_path):
    run_concurrently(_writer, [(tmp_path, "t.py::test_same", i) for i in range(8)])
    entries = Store(tmp_path).load("t.py::test_same").entries
    assert sorted(e["config"]["i"] for e in entries) == list(range(8))
    assert not list(tmp_path.glob("*.tmp"))


def test_writes_are_atomic_no_partial_file_on_failure(tmp_path, monkeypatch):
    store = Store(tmp_path)
    store.record("t.py::a", [new_entry("p", {"x": 1}, "confirmed")])
    before = store.path_for("t.py::a").read_text()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr("os.replace", boom)
    with contextlib.suppress(OSError):
        store.record("t.py::a", [new_entry("p", {"x": 2}, "confirmed")])
    assert store.path_for("t.py::a").read_text() == before
    assert not list(tmp_path.glob("*.tmp"))


def test_a_corrupt_store_under_warnings_as_errors_still_keeps_new_entries(toy):
    toy.makepyfile(FLAWED.format(system="tank"))
    store = toy.path / ".cpsprop" / "store"
    store.mkdir(parents=True)
    nodeid = ("test_a_corrupt_store_under_warnings_as_errors_still_keeps_new_entries.py"
              "::test_tank")
    bad = store / file_name(nodeid)
    bad.write_text("{not: [valid\n")
    result = toy.runpytest("-W", "error::pytest_cpsprop.CpspropWarning")
    result.assert_outcomes(errors=1)  # the warning is an error, as asked...
    side = bad.with_name(bad.stem + ".recovered.yaml")
    [entry] = yaml.safe_load(side.read_text())["entries"]  # ...and nothing was lost
    assert entry["kind"] == "confirmed"
    assert bad.read_text() == "{not: [valid\n"
    # The side file is replayed on the next run.
    result = toy.runpytest("-W", "default")
    result.stdout.fnmatch_lines([f"*replayed stored {entry['key']}: still_failing*"])


def test_store_none_replays_nothing_and_writes_nothing(toy):
    """Seeds run independently of any store: a second run searches again
    rather than replaying the first run's counterexample."""
    toy.makepyfile(FLAWED.format(system="tank"))
    first = toy.runpytest("--cps-store=none", "--cps-report=one.json")
    first.assert_outcomes(failed=1)
    first.stdout.fnmatch_lines(["cpsprop: * store none (no replay, nothing stored*"])
    assert not (toy.path / ".cpsprop").exists()
    toy.makeini("[pytest]\ncps_store = none\n")
    second = toy.runpytest("--cps-report=two.json")
    second.assert_outcomes(failed=1)
    assert not (toy.path / ".cpsprop").exists()
    one, two = (json.loads((toy.path / f).read_text())["tests"][0]
                for f in ("one.json", "two.json"))
    assert two["replays"] == [] and two["examples"] == one["examples"] > 0
    assert two["counterexample"] == one["counterexample"]
