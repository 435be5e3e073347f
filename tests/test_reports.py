"""Reports: JSON (against its schema), JUnit properties, artifacts, summary, xdist."""

import json
import xml.etree.ElementTree as ET
from importlib import resources

import jsonschema
import pytest

SUITE = """
import pytest
from pytest_cpsprop import ConfirmedViolation

@pytest.mark.stl("always(level < 10.0)", system="tank", max_examples=300, name="rim")
def test_flawed():
    pass

@pytest.mark.xfail(raises=ConfirmedViolation, strict=True)
@pytest.mark.stl("always(level < 9.8)", system="tank", max_examples=300)
def test_known_bug():
    pass

@pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=40)
def test_patched():
    pass

@pytest.mark.stl("always(level < 10.0)", system="wrong_patched_tank", max_examples=300)
def test_mismatch():
    pass

def test_plain():
    pass
"""


def schema():
    return json.loads(resources.files("pytest_cpsprop").joinpath("report_schema.json")
                      .read_text())


def load(path):
    doc = json.loads(path.read_text())
    jsonschema.validate(doc, schema())
    return doc


def test_json_report_validates_and_holds_every_field(toy):
    toy.makepyfile(SUITE)
    result = toy.runpytest("--cps-report=out/report.json", "--cps-seed=5")
    result.assert_outcomes(failed=2, passed=2, xfailed=1)
    doc = load(toy.path / "out" / "report.json")
    assert doc["seed"] == 5 and doc["profile"] == "default"
    tests = {t["nodeid"].split("::")[-1]: t for t in doc["tests"]}
    assert set(tests) == {"test_flawed", "test_known_bug", "test_patched", "test_mismatch"}
    assert tests["test_flawed"]["outcome"] == "failed"
    assert tests["test_flawed"]["name"] == "rim"
    assert tests["test_known_bug"]["outcome"] == "xfailed"
    assert tests["test_patched"]["outcome"] == "passed"
    assert tests["test_patched"]["surrogate"]["verdict"] == "satisfied"
    assert tests["test_patched"]["full"] is None
    assert tests["test_mismatch"]["full"]["verdict"] == "not_reproduced"
    for t in tests.values():
        assert t["slice"]["kept"] == ["tank", "controller"]
        assert t["slice"]["dropped"] == ["alarm"]


def test_json_report_of_full_mode_and_campaign_validates(toy):
    toy.makepyfile(SUITE)
    toy.runpytest("--cps-full", "--cps-conformance=4", "--cps-report=full.json",
                  "-k", "patched")
    doc = load(toy.path / "full.json")
    assert doc["profile"] == "full"
    assert doc["tests"][0]["agreement"]["configs"] == 4
    toy.runpytest("--cps-campaign=30", "--cps-report=campaign.json", "-k", "flawed",
                  "--cps-artifacts=art")
    doc = load(toy.path / "campaign.json")
    c = doc["tests"][0]["campaign"]
    assert c["runs"] == 30 and 0 < c["violations"] <= 30 and c["interrupted"] is False
    assert c["confirmed"] == sum(d["full"] == "confirmed" for d in doc["tests"][0]["distinct"])
    # The campaign wrote its table and its margin-space scatter.
    [folder] = (toy.path / "art").iterdir()
    table = (folder / "campaign.csv").read_text().splitlines()
    assert len(table) == 31 and table[0].startswith("run,violated,robustness")
    assert (folder / "margins.png").stat().st_size > 0


def test_junit_xml_carries_the_verdicts(toy):
    toy.makepyfile(SUITE)
    toy.runpytest("--junit-xml=junit.xml")
    root = ET.parse(toy.path / "junit.xml").getroot()
    props = {}
    for case in root.iter("testcase"):
        props[case.get("name")] = {p.get("name"): p.get("value")
                                   for p in case.iter("property")}
    assert props["test_flawed"]["cps_surrogate_verdict"] == "violated"
    assert props["test_flawed"]["cps_full_verdict"] == "confirmed"
    assert float(props["test_flawed"]["cps_surrogate_robustness"]) < 0
    assert props["test_patched"]["cps_examples"] == "40"
    assert props["test_patched"]["cps_kind"] == "passed"
    assert props["test_plain"] == {}


def test_terminal_summary_has_one_row_per_stl_test(toy):
    toy.makepyfile(SUITE)
    result = toy.runpytest()
    result.stdout.fnmatch_lines([
        "*= cpsprop =*",
        "test * examples * surrogate * full * agree * t_sur * t_full",
        "*test_flawed * violated * confirmed*",
        "*test_known_bug * violated * confirmed*",
        "*test_patched * 40 * satisfied*",
        "*test_mismatch * violated * not_reproduced*",
    ])


def test_artifacts_are_written_for_every_counterexample(toy):
    toy.makepyfile(SUITE)
    toy.runpytest("--cps-artifacts=art", "-k", "flawed")
    [folder] = (toy.path / "art").iterdir()
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["counterexample.png", "counterexample.yaml", "full.csv", "full.npz",
                     "surrogate.csv", "surrogate.npz"]
    header = (folder / "full.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "level" in header and header[-1] == "robustness"
    import numpy as np

    data = np.load(folder / "surrogate.npz")
    assert (data["robustness"] < 0).any()


def test_without_matplotlib_plots_are_skipped_with_one_note(toy):
    toy.makepyfile(SUITE)
    toy.makeconftest(toy.path.joinpath("conftest.py").read_text()
                     + "\nimport sys\nsys.modules['matplotlib'] = None\n")
    result = toy.runpytest("--cps-artifacts=art", "-k", "flawed or known_bug")
    result.assert_outcomes(failed=1, xfailed=1)
    assert result.stdout.str().count("note: plots skipped: matplotlib is not installed") == 1
    for folder in (toy.path / "art").iterdir():
        names = {p.name for p in folder.iterdir()}
        assert "counterexample.yaml" in names and not any(n.endswith(".png") for n in names)


def _verdicts(doc):
    return {t["nodeid"]: (t["surrogate"]["verdict"], (t["full"] or {}).get("verdict"),
                          t["counterexample"], t["examples"]) for t in doc["tests"]}


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_xdist_gives_the_same_verdicts_as_a_serial_run(toy):
    pytest.importorskip("xdist")
    toy.makepyfile(SUITE)
    serial = toy.runpytest_subprocess("--cps-report=serial.json", "--cps-store=s1",
                                      "--cps-seed=3", "-p", "no:cacheprovider")
    parallel = toy.runpytest_subprocess("--cps-report=xdist.json", "--cps-store=s2",
                                        "--cps-seed=3", "-n", "2", "-p", "no:cacheprovider")
    assert serial.ret == parallel.ret == 1
    a, b = load(toy.path / "serial.json"), load(toy.path / "xdist.json")
    assert _verdicts(a) == _verdicts(b)
    # The controller alone wrote the store: one file per failing test, all entries
    # kept, and one for the passing test with the transference margin it learned.
    files1 = sorted(p.name for p in (toy.path / "s1").glob("*.yaml"))
    files2 = sorted(p.name for p in (toy.path / "s2").glob("*.yaml"))
    assert files1 == files2 and len(files1) == 4
    parallel.stdout.fnmatch_lines(["*= cpsprop =*"])
    assert parallel.stdout.str().count("= cpsprop =") == 1


def test_progress_is_silent_when_output_is_not_a_terminal(toy):
    toy.makepyfile(SUITE)
    result = toy.runpytest("-v", "-k", "patched")
    assert "best robustness" not in result.stdout.str()


def test_progress_is_shown_on_a_terminal_and_erased(toy, monkeypatch):
    from pytest_cpsprop import session

    shown = []
    monkeypatch.setattr(session._Progress, "_write", lambda self, text: shown.append(text))
    monkeypatch.setattr(session, "_progress", lambda config, nodeid:
                        session._Progress(None, None, nodeid))
    toy.makepyfile(SUITE)
    toy.runpytest("-k", "patched")
    assert any("40 examples, best robustness" in line for line in shown)
    assert shown[-1] == ""  # the line is erased before the outcome is printed


def test_tests_that_error_before_the_search_are_in_the_json_report(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="no_such_fixture")
        def test_missing():
            pass
    """)
    result = toy.runpytest("--cps-report=r.json")
    result.assert_outcomes(errors=1)
    [t] = load(toy.path / "r.json")["tests"]
    assert t["outcome"] == "error" and t["kind"] == "error"
    assert "names no fixture" in t["error"]


CAMPAIGN_OF_A_WRONG_STAND_IN = """
import pytest

@pytest.mark.stl("always(level < 10.0)", system="wrong_tank", max_examples=40)
def test_wrong():
    pass
"""


def test_a_campaign_counts_the_violations_the_full_model_confirmed(toy):
    # the overfilling stand-in violates on many configurations the real tank
    # holds: the test's row shows the worst confirmed one, and the campaign
    # line must not let that stand for all of them
    toy.makepyfile(test_wrong=CAMPAIGN_OF_A_WRONG_STAND_IN)
    result = toy.runpytest("--cps-campaign=40", "--cps-report=r.json", "-p", "no:randomly")
    [t] = load(toy.path / "r.json")["tests"]
    verdicts = [d["full"] for d in t["distinct"]]
    confirmed = verdicts.count("confirmed")
    assert 0 < confirmed < len(verdicts)   # both kinds occur
    assert t["campaign"]["confirmed"] == confirmed
    header = next(i for i, x in enumerate(result.outlines) if x.startswith("campaign "))
    assert result.outlines[header].split()[1:5] == ["runs", "distinct", "violations",
                                                    "confirmed"]
    row = result.outlines[header + 1].split()
    assert row[:4] == ["test_wrong.py::test_wrong", "40", str(len(verdicts)), str(confirmed)]
