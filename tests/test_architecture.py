"""The package's layering: no import cycles, deferred imports only at the
heavy third-party boundary and at the plugin's way into the pipeline, both
listed in ``pytest_cpsprop/layers.py``, and a plugin that loads no more than
its light modules until an stl test appears."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest_cpsprop
from pytest_cpsprop.layers import (
    DEFERRED_BY_PLUGIN,
    HEAVY_MODULES,
    HEAVY_PACKAGES,
    PLUGIN_MODULES,
)

ROOT = Path(pytest_cpsprop.__file__).parent
PACKAGE = "pytest_cpsprop"


def modules() -> dict[str, Path]:
    """Every module of the package, by dotted name."""
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join((PACKAGE, *parts))] = path
    return out


def _resolve(node: ast.ImportFrom | ast.Import, here: str, is_package: bool) -> list[str]:
    """The modules an import statement names (absolute)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = here if is_package else here.rpartition(".")[0]
    for _ in range(node.level - 1):
        base = base.rpartition(".")[0]
    prefix = base if node.level else ""
    target = ".".join(p for p in (prefix, node.module or "") if p)
    known = modules()
    # "from . import x" names a submodule when x is one
    names = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
    return names or [target]


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def load_time_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """Imports executed when the module loads (not those under TYPE_CHECKING,
    not those inside functions)."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(body: list[ast.stmt]) -> None:
        for node in body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found.append(node)
            elif isinstance(node, ast.If) and not _is_type_checking(node):
                visit(node.body)
                visit(node.orelse)
            elif isinstance(node, ast.Try):
                visit(node.body)
                for handler in node.handlers:
                    visit(handler.body)

    visit(tree.body)
    return found


def deferred_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """Imports inside functions and methods."""
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out += [n for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))]
    return out


def graph() -> dict[str, set[str]]:
    known = modules()
    edges: dict[str, set[str]] = {}
    for name, path in known.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        targets = set()
        for node in load_time_imports(tree):
            for t in _resolve(node, name, path.name == "__init__.py"):
                if t in known and t != name:
                    targets.add(t)
        edges[name] = targets
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    found, state = [], {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = "open"
        for nxt in sorted(edges[node]):
            if state.get(nxt) == "open":
                found.append([*path[path.index(nxt):], nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    return found


def test_the_package_has_no_import_cycle():
    edges = graph()
    assert len(edges) > 25   # the graph really was read
    assert "pytest_cpsprop.harness" in edges["pytest_cpsprop.pipeline"]
    assert cycles(edges) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_deferred_imports_only_cross_the_heavy_boundary():
    """...or, in plugin.py alone, the way into the pipeline."""
    wrong = []
    for name, path in modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in deferred_imports(tree):
            for target in _resolve(node, name, path.name == "__init__.py"):
                root = target.split(".")[0]
                own = target.removeprefix(PACKAGE + ".")
                if root == PACKAGE and own in HEAVY_MODULES:
                    continue
                if name == f"{PACKAGE}.plugin" and own in DEFERRED_BY_PLUGIN:
                    continue
                if root in HEAVY_PACKAGES:
                    continue
                wrong.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {target}")
    assert wrong == []


def test_heavy_modules_are_the_ones_that_import_a_heavy_package_at_load():
    """The list in layers.py is true: each entry imports a heavy package at
    load, and no other module does."""
    heavy = set()
    for name, path in modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in load_time_imports(tree):
            if any(t.split(".")[0] in HEAVY_PACKAGES
                   for t in _resolve(node, name, path.name == "__init__.py")):
                heavy.add(name.removeprefix(PACKAGE + "."))
    assert heavy == set(HEAVY_MODULES)


def _probe(code: str) -> list[list[str]]:
    """Run ``code`` in a fresh interpreter; each line it prints is a list of names."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    return [eval(line) for line in out]   # our own probe's output


def test_the_plugins_lists_name_modules_of_the_package():
    everything = {m.removeprefix(PACKAGE + ".") for m in modules()}
    assert PLUGIN_MODULES <= everything and DEFERRED_BY_PLUGIN <= everything
    assert not PLUGIN_MODULES & (DEFERRED_BY_PLUGIN | HEAVY_MODULES)
    assert {"numpy", "hypothesis", "yaml"} <= HEAVY_PACKAGES


def test_loading_the_plugin_loads_only_its_light_modules():
    """What pytest pays in every session: the plugin's own light modules and
    nothing else, no third-party package, no pipeline (``layers.PLUGIN_MODULES``)."""
    pytest_alone, added = _probe(
        "import sys, pytest\n"
        "before = set(sys.modules); print(sorted(before))\n"
        "import pytest_cpsprop.plugin\n"
        "print(sorted(set(sys.modules) - before))")
    own = {m for m in added if m.split(".")[0] == PACKAGE}
    assert own == {PACKAGE} | {f"{PACKAGE}.{m}" for m in PLUGIN_MODULES}
    # beyond what pytest itself loads, at most a standard-library module
    others = {m for m in added if m not in own}
    assert {m for m in others if m.split(".")[0] not in sys.stdlib_module_names} == set()
    loaded = {m.split(".")[0] for m in [*pytest_alone, *added]}
    assert not loaded & HEAVY_PACKAGES
    assert not loaded & {"numpy", "hypothesis", "yaml"}


def test_a_session_without_stl_tests_never_loads_the_pipeline(pytester):
    """Every hook of a session (options, header, collection, the summary, the
    end) runs on the light modules while no test is marked stl; a JSON report
    asked for adds its writer, not the pipeline; one marked test, collected,
    brings the pipeline in."""
    pytester.makeconftest("""
        import sys
        import pytest

        @pytest.hookimpl(trylast=True)
        def pytest_unconfigure(config):
            own = sorted(m for m in sys.modules if m.split(".")[0] == "pytest_cpsprop")
            (config.rootpath / "loaded.txt").write_text(repr(own))
    """)
    pytester.makepyfile(test_plain="""
        import pytest

        @pytest.mark.parametrize("n", range(3))
        def test_ordinary(n):
            assert n < 3
    """)

    def loaded(*args: str) -> set[str]:
        assert pytester.runpytest_subprocess("-p", "no:randomly", *args).ret == 0
        return {m.removeprefix(PACKAGE + ".")
                for m in eval((pytester.path / "loaded.txt").read_text())}

    assert loaded() == {PACKAGE} | PLUGIN_MODULES
    # the plugin's warning, named in a filter, is one of the light modules'
    assert loaded("-W", "error::pytest_cpsprop.CpspropWarning") == {PACKAGE} | PLUGIN_MODULES
    assert loaded("--cps-report=r.json") == {PACKAGE, "report", "results"} | PLUGIN_MODULES
    assert (pytester.path / "r.json").exists()
    pytester.makepyfile(test_marked="""
        import pytest

        @pytest.mark.stl("always(level < 10.0)", system="tank")
        @pytest.mark.skip(reason="collected, never run")
        def test_marked():
            pass
    """)
    with_marked = loaded()
    assert {"session", "pipeline", "api", "stl", "store"} <= with_marked


def test_the_first_search_loads_every_module():
    """Hypothesis draws some numbers from literals of the modules loaded when
    it runs: before a search the session loads every module of the package,
    whichever tests ran before, so a seed searches alike serially and on
    xdist."""
    before, after = _probe(
        "import sys, pytest_cpsprop.plugin, pytest_cpsprop.session as s\n"
        "print(sorted(m for m in sys.modules if m.startswith('pytest_cpsprop')))\n"
        "s._load_every_module()\n"
        "print(sorted(m for m in sys.modules if m.startswith('pytest_cpsprop')))")
    heavy = {f"{PACKAGE}.{m}" for m in HEAVY_MODULES}
    assert not heavy & set(before)
    assert set(after) == set(modules())


def test_no_module_of_the_package_is_imported_as_an_attribute_of_it():
    """``from . import x`` takes the package's attribute ``x`` when it has one,
    without looking in sys.modules. pytester drops the modules first imported
    during an in-process run, but not the package's attributes, so after such
    a run the next one would mix the dropped copy of ``x`` with fresh copies of
    the rest (two ``Space`` classes, and isinstance failing between them).
    ``import pytest_cpsprop.x as x`` and ``from .x import y`` look in
    sys.modules."""
    known = modules()
    found = []
    for name, path in known.items():
        tree = ast.parse(path.read_text())
        for node in load_time_imports(tree) + deferred_imports(tree):
            if isinstance(node, ast.ImportFrom) and node.module is None:
                found += [f"{name}: {ast.unparse(node)}"
                          for target in _resolve(node, name, path.name == "__init__.py")
                          if target in known   # a module, not a name (__version__)
                          and target.rpartition(".")[2] in {a.name for a in node.names}]
    assert found == []


PYTESTER_OF_STL_TESTS = '''
# numpy cannot be imported twice in one process: a pytester suite imports it
# (and what the plugin defers with it) once, here, as this suite's conftest does
import hypothesis
import numpy
import yaml

pytest_plugins = ["pytester"]

TOY = {toy!r}
CONFTEST = {conftest!r}
TEST = """
import pytest

@pytest.mark.stl("always(level < 10.0)", system="patched_tank", max_examples=5)
def test_rim():
    pass
"""


def test_two_in_process_runs(pytester):
    pytester.makepyfile(toy_plant=TOY)
    pytester.makeconftest(CONFTEST)
    pytester.syspathinsert()
    pytester.makepyfile(test_inner=TEST)
    for _ in range(2):   # the second meets what the first left behind
        pytester.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=1)
'''


def test_stl_tests_run_in_process_twice_under_pytester(pytester):
    """A user's own pytester tests of their stl tests: the pipeline is first
    imported inside the first in-process run, dropped after it, and imported
    again in the second, which must work as the first did (in a fresh
    interpreter: this suite's own imports would hide the fault)."""
    from conftest import TOY, TOY_CONFTEST

    pytester.makepyfile(test_outer=PYTESTER_OF_STL_TESTS.format(toy=TOY,
                                                                conftest=TOY_CONFTEST))
    result = pytester.runpytest_subprocess("-p", "no:randomly", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)
