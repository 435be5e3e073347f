"""Full-model runs in a worker process: whatever the full model does to its
process (exit, os._exit, a segmentation fault, a hang that swallows the
timeout), the session goes on, the verdict names the cause, and the
counterexample is stored."""

from __future__ import annotations

import json
import multiprocessing
import textwrap
from pathlib import Path

import pytest
import yaml

from pytest_cpsprop.worker import FullWorker

#: the hostile full models (tests/hostile_plant.py), copied into each project
HOSTILE = (Path(__file__).resolve().parent / "hostile_plant.py").read_text(encoding="utf-8")

TESTS = "import pytest\nimport hostile\nfrom toy_plant import tank_system\n" + "".join(
    textwrap.dedent(f'''

        @pytest.fixture
        def {name.lower()}():
            return tank_system(patched=False, tank=hostile.{name})

        @pytest.mark.stl("always(level < 10.0)", system="{name.lower()}", max_examples=60,
                         full_timeout=1.0)
        def test_{name}():
            pass
    ''') for name in ("ExitTank", "HardExitTank", "SegfaultTank", "StubbornTank")
) + "\n\ndef test_after():\n    pass\n"


def test_a_full_model_that_kills_its_process_is_a_named_fault_and_is_stored(toy):
    toy.makepyfile(hostile=HOSTILE, test_hostile=TESTS)
    result = toy.runpytest_subprocess("-p", "no:cacheprovider", "--cps-report=r.json")
    assert result.ret == 1   # tests failed: never 0 with a counterexample found
    result.assert_outcomes(failed=4, passed=1)   # and the session went on
    tests = {t["nodeid"].rsplit("test_", 1)[-1]: t
             for t in json.loads((toy.path / "r.json").read_text())["tests"]}
    reasons = {name: t["full"]["reason"] for name, t in tests.items()}
    assert tests["ExitTank"]["full"]["verdict"] == "error"
    assert "exited with status 3" in reasons["ExitTank"]
    assert "exited with status 0" in reasons["HardExitTank"]
    assert "SIGSEGV" in reasons["SegfaultTank"]
    assert tests["StubbornTank"]["full"]["verdict"] == "timeout"
    assert "killed" in reasons["StubbornTank"]
    stored = list((toy.path / ".cpsprop" / "store").glob("*.yaml"))
    assert len(stored) == 4
    for path in stored:
        [entry] = yaml.safe_load(path.read_text())["entries"]
        assert entry["kind"] == "full_fault" and entry["reason"]


def test_in_process_is_still_there_for_a_debugger(toy):
    toy.makepyfile(test_plain=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="tank", max_examples=60)
        def test_rim(cps_result):
            pass
    '''))
    result = toy.runpytest("-p", "no:cacheprovider", "--cps-full-inprocess")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*full       confirmed*"])


def test_a_system_that_cannot_be_pickled_runs_in_process_with_a_note(toy):
    toy.makepyfile(test_local=textwrap.dedent('''
        import pytest
        from toy_plant import Tank, tank_system

        @pytest.fixture
        def local_tank():
            class LocalTank(Tank):   # defined in a function: cannot be pickled
                pass
            return tank_system(patched=False, tank=LocalTank)

        @pytest.mark.stl("always(level < 10.0)", system="local_tank", max_examples=60)
        def test_rim():
            pass
    '''))
    result = toy.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*full       confirmed*",
                                 "*note: the full model of System * ran in-process: it "
                                 "cannot be sent to the worker process*"])


def test_a_counterexample_is_stored_before_its_escalation(toy):
    """A full model that kills the pytest process itself (here in-process,
    where nothing can shield the session): the counterexample was stored
    before the full model ran, so it is there after the kill."""
    toy.makepyfile(killer=textwrap.dedent('''
        import os
        import signal

        from toy_plant import Tank

        class KillerTank(Tank):
            def step(self, t, bus):
                if t > 0.5:
                    os.kill(os.getpid(), signal.SIGKILL)
                return super().step(t, bus)
    '''), test_killed=textwrap.dedent('''
        import pytest
        import killer
        from toy_plant import tank_system

        @pytest.fixture
        def killer_tank():
            return tank_system(patched=False, tank=killer.KillerTank)

        @pytest.mark.stl("always(level < 10.0)", system="killer_tank", max_examples=300)
        def test_rim():
            pass
    '''))
    result = toy.runpytest_subprocess("-p", "no:cacheprovider", "--cps-full-inprocess")
    assert result.ret not in (0, 1, 5)   # killed: no verdict came out
    [path] = (toy.path / ".cpsprop" / "store").glob("*.yaml")
    [entry] = yaml.safe_load(path.read_text())["entries"]
    assert entry["kind"] == "surrogate_only" and entry["reason"].startswith("provisional")


def test_a_settled_entry_keeps_no_provisional_reason(toy):
    toy.makepyfile(test_plain=textwrap.dedent('''
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="tank", max_examples=300)
        def test_rim():
            pass
    '''))
    toy.runpytest("-p", "no:cacheprovider").assert_outcomes(failed=1)
    [path] = (toy.path / ".cpsprop" / "store").glob("*.yaml")
    [entry] = yaml.safe_load(path.read_text())["entries"]
    assert entry["kind"] == "confirmed" and "reason" not in entry


def _thread_env(worker) -> dict:
    import pickle

    from spawned import ThreadEnv

    try:
        return worker.run("env", pickle.dumps(ThreadEnv()), {}, timeout=60.0).config
    finally:
        worker.close()


def test_workers_side_by_side_cap_their_blas_threads(monkeypatch):
    """n workers share the cores: each process's BLAS and OpenMP pools are
    sized cores // n (unless the user sized them); one worker is left alone."""
    import os

    from pytest_cpsprop.executor import LocalWorkers
    from pytest_cpsprop.worker import THREAD_VARIABLES, FullWorker

    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")   # the user's choice wins
    pool = LocalWorkers(2)
    assert pool.threads == max(1, (os.cpu_count() or 1) // 2)
    seen = _thread_env(FullWorker(pool.threads))
    assert seen.pop("MKL_NUM_THREADS") == "3"
    assert set(seen.values()) == {str(pool.threads)}
    assert LocalWorkers(1).threads is None
    alone = _thread_env(FullWorker())
    assert alone.pop("MKL_NUM_THREADS") == "3" and set(alone.values()) == {None}


def test_a_worker_that_could_not_start_can_still_be_closed(monkeypatch):
    # multiprocessing refuses to start a process while the main module is being
    # imported (a script without a __main__ guard): that error is the caller's
    # to see, and closing the executor afterwards must not raise another one
    class Refuses(multiprocessing.get_context("spawn").Process):
        def start(self):
            raise RuntimeError("bootstrapping")

    context = multiprocessing.get_context("spawn")
    monkeypatch.setattr(type(context), "Process", Refuses)
    worker = FullWorker()
    with pytest.raises(RuntimeError, match="bootstrapping"):
        worker._ensure()
    worker.close()
    assert worker._process is None
