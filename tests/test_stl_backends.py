"""The STL backends in a pytest session: numpy by default (rtamt and antlr4
never imported), rtamt where it imports and is asked for, a usage error
saying why and what to install where it is asked for and does not import;
and robustness that Hypothesis can always take (never NaN, never inf)."""

from __future__ import annotations

import pytest

from pytest_cpsprop import stl

needs_rtamt = pytest.mark.skipif(not stl.rtamt_available(),
                                 reason=f"rtamt does not import here: {stl.rtamt_problem()}")

# The tank (tests/toy_plant.py) overfills above a setpoint of about 9 with a
# low gain: `always(level < 10.0)` is violated there.
SAME_SIGN_INFINITIES = "always((prev(level > 9.0) iff prev(level > 9.0)) and (level < 10.0))"
SWAPPED = "always((level < 10.0) and (prev(level > 9.0) iff prev(level > 9.0)))"


def test_iff_of_two_infinities_is_a_verdict_not_an_error(toy):
    # Regression: rtamt's iff, -|a - b|, is NaN for prev(...) iff prev(...) at
    # sample 0 (inf - inf); the NaN reached hypothesis.target and the test
    # ERRORed with `InvalidArgument: observation=nan`, while the same formula
    # with the operands of `and` swapped failed correctly. Both fail now.
    toy.makepyfile(f"""
        import pytest

        @pytest.mark.stl({SAME_SIGN_INFINITIES!r}, system="tank", max_examples=60)
        def test_infinities_first():
            pass

        @pytest.mark.stl({SWAPPED!r}, system="tank", max_examples=60)
        def test_infinities_second():
            pass
    """)
    result = toy.runpytest("-p", "no:cacheprovider", "--cps-no-escalate")
    assert "InvalidArgument" not in result.stdout.str()
    result.assert_outcomes(failed=2)


def test_a_vacuous_property_gives_a_finite_robustness_to_the_search(toy):
    # prev(...) at sample 0 is +inf: satisfied, and hypothesis.target gets the
    # largest finite float instead of inf (it refuses inf as it refuses NaN).
    toy.makepyfile("""
        import sys
        import pytest

        @pytest.mark.stl("prev(level > 100.0)", system="patched_tank", max_examples=5)
        def test_vacuous(cps_result):
            assert cps_result.surrogate.robustness == sys.float_info.max
    """)
    toy.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=1)


def test_the_numpy_backend_imports_neither_rtamt_nor_antlr4(toy):
    # In a subprocess, so that nothing this suite imported counts.
    toy.makepyfile("""
        import sys
        import pytest

        def heavy():
            return sorted(m for m in ("rtamt", "antlr4") if m in sys.modules)

        @pytest.mark.stl("always(level < 10.0 => eventually[0:1](level - 0.5 < 10.0))",
                         system="patched_tank", max_examples=5)
        def test_marked(cps_result):
            assert cps_result.backend == "numpy"
            assert heavy() == []

        def test_after():
            assert heavy() == []
    """)
    result = toy.runpytest_subprocess("-p", "no:cacheprovider", "-p", "no:xdist",
                                      "--cps-stl-backend=numpy")
    result.assert_outcomes(passed=2)
    result = toy.runpytest_subprocess("-p", "no:cacheprovider", "-p", "no:xdist")  # auto
    result.assert_outcomes(passed=2)


BROKEN_RTAMT = "raise ModuleNotFoundError(\"No module named 'typing.io'\")\n"


@pytest.fixture
def without_rtamt(toy, monkeypatch):
    """The toy project where ``import rtamt`` fails as it does on Python 3.13
    (a stand-in package first on the path of the subprocess)."""
    shadow = toy.mkpydir("shadow")
    (shadow / "rtamt").mkdir()
    (shadow / "rtamt" / "__init__.py").write_text(BROKEN_RTAMT, encoding="utf-8")
    monkeypatch.setenv("PYTHONPATH", str(shadow), prepend=":")
    toy.makepyfile("""
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=3)
        def test_x(cps_result):
            assert cps_result.backend == "numpy"
    """)
    return toy


def test_asking_for_rtamt_where_it_cannot_import_is_a_usage_error(without_rtamt):
    result = without_rtamt.runpytest_subprocess("-p", "no:cacheprovider", "-p", "no:xdist",
                                                "--cps-stl-backend=rtamt")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    err = result.stderr.str()
    assert "--cps-stl-backend: the rtamt backend cannot be used" in err
    assert "typing.io" in err  # why
    assert "pip install 'pytest-cpsprop[rtamt]'" in err  # what to install
    assert "Traceback" not in err


def test_without_rtamt_the_default_backend_just_works(without_rtamt):
    result = without_rtamt.runpytest_subprocess("-p", "no:cacheprovider", "-p", "no:xdist")
    result.assert_outcomes(passed=1)


def test_the_api_says_why_and_what_to_install(without_rtamt):
    without_rtamt.makepyfile(test_api="""
        import pytest
        from pytest_cpsprop import stl
        from pytest_cpsprop.errors import PropertyError

        def test_compile():
            assert not stl.rtamt_available()
            with pytest.raises(PropertyError, match=r"typing\\.io.*pytest-cpsprop\\[rtamt\\]"):
                stl.parse("x > 0").compile(0.1, backend="rtamt")
            assert stl.parse("x > 0").compile(0.1).backend == "numpy"
    """)
    result = without_rtamt.runpytest_subprocess("-p", "no:cacheprovider", "-p", "no:xdist",
                                                "test_api.py")
    result.assert_outcomes(passed=1)


@needs_rtamt
def test_rtamt_backend_where_rtamt_imports(toy):
    toy.makepyfile("""
        import pytest

        @pytest.mark.stl("always((level > 0.0 iff level > -1.0) and level < 10.0)",
                         system="patched_tank", max_examples=3)
        def test_x(cps_result):
            assert cps_result.backend == "rtamt"
    """)
    toy.runpytest("-p", "no:cacheprovider", "--cps-stl-backend=rtamt").assert_outcomes(passed=1)
