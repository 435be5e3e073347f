"""Loading the plugin stays cheap: no heavy import until a marked test runs."""

import subprocess
import sys

HEAVY = ("numpy", "hypothesis", "rtamt", "pybullet", "yaml")


def imported_after(code: str) -> set[str]:
    probe = (code + f"\nimport sys\nprint('heavy:' + ','.join(m for m in {HEAVY!r} if m in "
             "sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    line = [x for x in out.splitlines() if x.startswith("heavy:")][-1]
    return set(filter(None, line[len("heavy:"):].split(",")))


def test_importing_the_plugin_imports_nothing_heavy():
    assert imported_after("import pytest_cpsprop.plugin, pytest_cpsprop") == set()


def test_describing_a_system_imports_nothing_heavy():
    code = ("from pytest_cpsprop import Component, System, Space, Float\n"
            "class C(Component):\n  writes=('x',)\n"
            "System([C()], Space([Float('a', 0, 1)]), duration=1.0)")
    assert imported_after(code) == set()


def test_a_session_without_stl_tests_imports_nothing_heavy(pytester):
    pytester.makepyfile(f"""
        import sys
        def test_plain():
            heavy = [m for m in {HEAVY!r} if m in sys.modules]
            assert heavy == [], heavy
    """)
    # hypothesis registers its own pytest plugin, which imports hypothesis itself:
    # disable it to see only what pytest-cpsprop imports.
    result = pytester.runpytest_subprocess("-p", "no:hypothesispytest", "-p", "no:xdist",
                                           "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def test_every_public_name_resolves():
    import pytest_cpsprop

    for name in pytest_cpsprop.__all__:
        assert getattr(pytest_cpsprop, name) is not None, name


def test_every_exported_name_is_listed_once():
    import pytest_cpsprop

    assert sorted(pytest_cpsprop.__all__) == sorted({*pytest_cpsprop._EXPORTS, "__version__"})
