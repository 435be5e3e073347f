"""Faults in a user's system: errors with the component, time and config; nothing lost."""

import yaml

FAULTS = """
import math
import pytest
from toy_plant import Controller, ReducedTank, tank_system

class CrashingController(Controller):
    def step(self, t, bus):
        if self.setpoint > 6.0 and t > 2.0:
            raise ZeroDivisionError("gain schedule divided by zero")
        return super().step(t, bus)

class NanTank(ReducedTank):
    def step(self, t, bus):
        out = super().step(t, bus)
        if t > 3.0 and self.level > 4.0:
            return {"level": math.nan}
        return out

@pytest.fixture
def crashing():
    return tank_system(patched=True, controller=CrashingController)

@pytest.fixture
def nan_tank():
    return tank_system(patched=True, stand_in=NanTank)

@pytest.fixture
def not_a_system():
    return {"components": []}

@pytest.mark.stl("always(level < 10.0)", system="crashing", max_examples=200)
def test_component_raises():
    pass

@pytest.mark.stl("always(level < 10.0)", system="nan_tank", max_examples=200)
def test_nan_signal():
    pass

@pytest.mark.stl("always(level < 10.0)", system="no_such_fixture")
def test_missing_fixture():
    pass

@pytest.mark.stl("always(level < 10.0)", system="not_a_system")
def test_wrong_fixture():
    pass

@pytest.mark.stl("always(lvl < 10.0)", system="tank")
def test_unknown_signal():
    pass
"""


def test_each_fault_is_an_error_with_a_clear_message(toy):
    toy.makepyfile(FAULTS)
    result = toy.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(errors=5)
    out = result.stdout.str()
    assert "Traceback" not in out
    # A component that raises: the component, the time, and the config.
    result.stdout.fnmatch_lines([
        "*ERROR at setup of test_component_raises*",
        "*component 'controller' raised ZeroDivisionError: gain schedule divided by zero "
        "at t=*surrogate run*",
        "*configuration (kept in the store as a crash entry):*",
        "*setpoint: *",
    ])
    # NaN in a property signal: the signal, the time, the config; never a verdict.
    result.stdout.fnmatch_lines(["*signal 'level' is nan at t=*surrogate run*config*"])
    result.stdout.fnmatch_lines([
        "*system='no_such_fixture' names no fixture visible to*test_missing_fixture*"])
    result.stdout.fnmatch_lines([
        "*fixture 'not_a_system' returned dict*not a pytest_cpsprop.System*"])
    result.stdout.fnmatch_lines(["*reads 'lvl', which no component writes*",
                                 "*signals available: alarm, inflow, level*"])


def test_crash_configuration_is_kept_in_the_store(toy):
    toy.makepyfile(FAULTS)
    toy.runpytest("-k", "component_raises or nan_signal")
    paths = sorted((toy.path / ".cpsprop" / "store").glob("*.yaml"))
    entries = {p.name.split("-")[0]: yaml.safe_load(p.read_text())["entries"][0]
               for p in paths}
    crash = entries["test_crash_configuration_is_kept_in_the_store.py_test_component_raises"]
    assert crash["kind"] == "crash"
    assert crash["config"]["setpoint"] > 6.0
    assert "ZeroDivisionError" in crash["reason"]
    nan = entries["test_crash_configuration_is_kept_in_the_store.py_test_nan_signal"]
    assert nan["kind"] == "crash" and "nan" in nan["reason"]


def test_keyboard_interrupt_keeps_the_best_configuration_so_far(toy):
    toy.makepyfile("""
        import pytest
        from toy_plant import Controller, tank_system

        class Impatient(Controller):
            runs = 0
            def reset(self, config):
                Impatient.runs += 1
                if Impatient.runs > 20:
                    raise KeyboardInterrupt
                return super().reset(config)

        @pytest.fixture
        def impatient():
            return tank_system(patched=True, controller=Impatient)

        @pytest.mark.stl("always(level < 10.0)", system="impatient", max_examples=500)
        def test_interrupted():
            pass
    """)
    result = toy.runpytest_subprocess()  # a real Ctrl-C must not reach the outer run
    assert result.ret == 2  # interrupted
    [path] = (toy.path / ".cpsprop" / "store").glob("*.yaml")
    [entry] = yaml.safe_load(path.read_text())["entries"]
    assert entry["kind"] == "interrupted"
    assert entry["surrogate_robustness"] is not None


FAULT_INJECTION = """
import time
import zlib
import pytest
from toy_plant import Tank, tank_system

class FlakyFullTank(Tank):
    '''A full model that crashes on a third of the configurations and hangs on another.'''
    def reset(self, config):
        self.bucket = zlib.crc32(repr(sorted(config.items())).encode()) % 3
        return super().reset(config)

    def step(self, t, bus):
        if t > 0.5 and self.bucket == 0:
            raise OSError("physics server went away")
        if t > 0.5 and self.bucket == 1:
            time.sleep(0.05)
        return super().step(t, bus)

@pytest.fixture
def flaky_full():
    return tank_system(patched=False, tank=FlakyFullTank)

@pytest.mark.stl("always(level < 10.0)", system="flaky_full", full_timeout=0.3)
def test_campaign_with_faults():
    pass
"""


def test_fault_injection_campaign_keeps_every_counterexample(toy):
    import json

    toy.makepyfile(FAULT_INJECTION)
    result = toy.runpytest("--cps-campaign=60", "--cps-report=report.json")
    result.assert_outcomes(failed=1)
    [t] = json.loads((toy.path / "report.json").read_text())["tests"]
    distinct = t["campaign"]["violations"]
    assert distinct >= 6
    [path] = (toy.path / ".cpsprop" / "store").glob("*.yaml")
    entries = yaml.safe_load(path.read_text())["entries"]
    # Every surrogate counterexample is in the store, whatever the full model did.
    assert len(entries) == distinct
    kinds = {e["kind"] for e in entries}
    verdicts = {e["full_verdict"] for e in entries}
    assert "full_fault" in kinds and "confirmed" in kinds
    assert {"error", "timeout", "confirmed"} <= verdicts
    faulted = [e for e in entries if e["kind"] == "full_fault"]
    assert all(e["reason"] for e in faulted)
    # The report carries each one, faulted ones marked with the reason.
    assert len(t["distinct"]) == distinct
    assert {"error", "timeout", "confirmed"} <= {d["full"] for d in t["distinct"]}
    assert all(d["reason"] for d in t["distinct"] if d["full"] in ("error", "timeout"))


BAD_SPACES = """
import pytest
from pytest_cpsprop import Float, Space, System
from toy_plant import Alarm, Controller, Tank

def build(space):
    return System([Tank(), Controller(), Alarm()], space, duration=5.0)

@pytest.fixture
def empty():
    return build(Space([]))

@pytest.fixture
def inverted():
    return build(Space([Float("level0", 5, 1)]))

@pytest.fixture
def contradictory():
    return build(Space([Float("a", 0, 1), Float("b", 2, 3)], ["b <= a"]))

@pytest.fixture
def from_yaml(request):
    return build(Space.from_yaml(request.path.parent / "space.yaml"))

@pytest.mark.stl("always(level < 10)", system="empty")
def test_empty():
    pass

@pytest.mark.stl("always(level < 10)", system="inverted")
def test_inverted():
    pass

@pytest.mark.stl("always(level < 10)", system="contradictory")
def test_contradictory():
    pass

@pytest.mark.stl("always(level < 10)", system="from_yaml")
def test_python_tag():
    pass
"""


def test_bad_spaces_are_errors_naming_the_fixture_and_the_parameter(toy):
    toy.makepyfile(BAD_SPACES)
    (toy.path / "space.yaml").write_text(
        "parameters:\n  level0: !!python/object/apply:os.system ['echo owned']\n")
    result = toy.runpytest()
    result.assert_outcomes(errors=4)
    assert "owned" not in result.stdout.str()
    result.stdout.fnmatch_lines([
        "*fixture 'empty' could not build its System: SpaceError: the configuration space "
        "is empty*"])
    result.stdout.fnmatch_lines(["*fixture 'inverted'*parameter 'level0': low 5 > high 1*"])
    result.stdout.fnmatch_lines(["*fixture 'contradictory'*parameter '*': the ordering "
                                 "constraints leave no value*"])
    result.stdout.fnmatch_lines(["*fixture 'from_yaml'*space.yaml, line 2 column 11: *only "
                                 "plain YAML*"])
