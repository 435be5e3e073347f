"""The stl marker: registration, argument checks, and collection-time errors."""

import pytest


def test_marker_is_registered(pytester):
    result = pytester.runpytest("--markers")
    result.stdout.fnmatch_lines(["@pytest.mark.stl(property, *, system, max_examples=*"])


def test_strict_markers_accepts_stl(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 20.0)", system="tank", max_examples=5)
        def test_ok():
            pass
    """)
    toy.runpytest("--strict-markers").assert_outcomes(passed=1)


@pytest.mark.parametrize("args, needle", [
    ('"always(level < 1)", system="tank", budget=3', "unknown keyword argument(s) budget"),
    ('"always(level < 1)", system="tank", max_examples=-1',
     "max_examples must be a positive integer, got -1"),
    ('"always(level < 1)", system="tank", max_examples="many"',
     "max_examples must be a positive integer, got 'many'"),
    ('"always(level < 1)", system="tank", full_timeout=0', "full_timeout must be"),
    ('"always(level < 1)", system="tank", escalate="no"', "escalate must be True or False"),
    ('"always(level < 1)"', "system= is required"),
    ('"always(level < 1)", system=42', "system must be the name of a fixture"),
    ('system="tank"', "exactly one positional argument"),
    ('"", system="tank"', "non-empty string"),
])
def test_bad_marker_arguments_fail_collection_naming_the_argument(toy, args, needle):
    toy.makepyfile(f"""
        import pytest
        @pytest.mark.stl({args})
        def test_bad():
            pass

        def test_unrelated():
            pass
    """)
    result = toy.runpytest()
    assert result.ret == pytest.ExitCode.INTERRUPTED
    result.stdout.fnmatch_lines(["*ERROR collecting*test_bad*", f"*{needle}*"])
    assert "Traceback" not in result.stdout.str()


def test_stl_syntax_error_is_a_collection_error_with_position(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always((level < 10.0) implies", system="tank")
        def test_typo():
            pass
    """)
    result = toy.runpytest()
    assert result.ret == pytest.ExitCode.INTERRUPTED
    out = result.stdout.str()
    assert "test_typo" in out
    assert "always((level < 10.0) implies" in out
    assert "1:" in out  # line:column of the problem
    assert "^" in out   # a caret under the position


def test_two_stl_markers_on_one_test_are_refused(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="tank")
        @pytest.mark.stl("always(level > -1.0)", system="tank")
        def test_two():
            pass
    """)
    result = toy.runpytest()
    result.stdout.fnmatch_lines(["*one stl marker per test*"])


def test_cps_result_without_marker_is_a_clear_error(toy):
    toy.makepyfile("""
        def test_plain(cps_result):
            pass
    """)
    result = toy.runpytest()
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*cps_result fixture needs @pytest.mark.stl*"])


def test_marker_on_a_class_applies_to_its_tests(toy):
    toy.makepyfile("""
        import pytest
        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=10)
        class TestTank:
            def test_a(self, cps_result):
                assert cps_result.examples == 10
    """)
    toy.runpytest().assert_outcomes(passed=1)
