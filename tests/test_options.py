"""Options and their ini twins; bad values are usage errors naming their source."""

import pytest

from pytest_cpsprop import stl
from pytest_cpsprop.options import OPTIONS


def test_every_option_is_in_help_with_its_ini_twin(pytester):
    result = pytester.runpytest("--help")
    out = result.stdout.str()
    assert "cpsprop:" in out or "property-scoped testing" in out
    for opt in OPTIONS:
        assert f"--{opt.name}" in out
        assert opt.ini in out


@pytest.mark.parametrize("args, needle", [
    (["--cps-max-examples=0"], "--cps-max-examples: must be at least 1, got '0'"),
    (["--cps-max-examples=lots"], "--cps-max-examples: expected an integer, got 'lots'"),
    (["--cps-seed=-3"], "--cps-seed: must be at least 0"),
    (["--cps-stl-backend=fast"], "--cps-stl-backend: must be one of auto, numpy, rtamt"),
    (["--cps-full-timeout=nan"], "--cps-full-timeout: expected a finite number"),
    (["--cps-conformance=-1"], "--cps-conformance: must be at least 0"),
])
def test_bad_command_line_values_are_usage_errors(pytester, args, needle):
    result = pytester.runpytest(*args)
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines([f"*{needle}*"])


def test_bad_ini_value_names_the_ini_key_and_file(pytester):
    pytester.makeini("[pytest]\ncps_max_examples = -5\n")
    result = pytester.runpytest()
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*ini option cps_max_examples (in *tox.ini): must be at "
                                 "least 1, got '-5'*"])


def test_ini_values_are_used_and_the_command_line_wins(toy):
    toy.makeini("[pytest]\ncps_max_examples = 7\ncps_seed = 99\n")
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="patched_tank")
        def test_budget(cps_result, request):
            want = int(request.config.getoption("--cps-max-examples") or 7)
            assert cps_result.examples == want
    """)
    result = toy.runpytest()
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*seed 99*"])
    toy.runpytest("--cps-max-examples=3").assert_outcomes(passed=1)


def test_plugin_can_be_disabled(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="tank")
        def test_x():
            pass
    """)
    result = toy.runpytest("-p", "no:cpsprop")
    result.assert_outcomes(passed=1)
    assert "cpsprop:" not in result.stdout.str()


@pytest.mark.skipif(not stl.rtamt_available(),
                    reason=f"rtamt does not import here: {stl.rtamt_problem()}")
def test_stl_backend_choice_reaches_the_result(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=3)
        def test_x(cps_result):
            assert cps_result.backend == "rtamt"
    """)
    toy.runpytest("-o", "cps_stl_backend=rtamt").assert_outcomes(passed=1)


def test_precedence_is_command_line_then_marker_then_ini(toy):
    toy.makeini("[pytest]\ncps_max_examples = 7\ncps_conformance = 3\n")
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=11,
                         conformance=2)
        def test_marker(cps_result, request):
            cli = request.config.getoption("cps_max_examples")
            assert cps_result.budget == (int(cli) if cli else 11)
            assert cps_result.agreement["configs"] == 2

        @pytest.mark.stl("always(level < 10.0)", system="patched_tank")
        def test_ini(cps_result):
            assert cps_result.agreement["configs"] == 3
    """)
    toy.runpytest("--cps-full", "--cps-full-factor=1").assert_outcomes(passed=2)
    toy.runpytest("--cps-full", "--cps-full-factor=1",
                  "--cps-max-examples=5").assert_outcomes(passed=2)


def test_a_zero_full_timeout_is_refused(pytester):
    result = pytester.runpytest("--cps-full-timeout=0")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
