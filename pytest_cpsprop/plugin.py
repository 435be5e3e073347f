"""pytest hooks of pytest-cpsprop (and only hooks, plus the two fixtures).

pytest loads this module in every session, most of which have no stl test,
so loading it imports pytest, the standard library and the plugin's light
modules alone (``layers.PLUGIN_MODULES``: the options, the marker, the run
state). The pipeline comes with ``session`` (and the messages with
``report``), which the hooks below import where they first have an stl test
or its result in hand (``layers.DEFERRED_BY_PLUGIN``); numpy, Hypothesis,
rtamt and any simulator come later still. Results travel as plain data on
the teardown report, so under xdist the controller alone writes the store,
the JSON report and the summary.

The deferred modules are imported by their full name (``import
pytest_cpsprop.session as glue``), which looks in ``sys.modules`` every time,
not as ``from . import session``, which takes the package's attribute when it
has one: pytester drops the modules first imported during an in-process run,
and the attribute left behind would pair the next run's fixtures with the
previous run's pipeline (two ``System`` classes, and a System rejected as
not one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pytest

import pytest_cpsprop.options as options
import pytest_cpsprop.state as state

from .errors import CpsError
from .failures import CheckError, PropertyViolation
from .marker import SIGNATURE, StlSpec

if TYPE_CHECKING:  # pragma: no cover
    from .pipeline import Checked

STATE = pytest.StashKey[state.RunState]()
SPEC = pytest.StashKey[StlSpec]()
CHECKED: pytest.StashKey[Checked] = pytest.StashKey()   # Checked: only a type here
REPORT_KEY = "cpsprop"


def pytest_addoption(parser: pytest.Parser) -> None:
    """Register the ``cpsprop`` option group and the ``cps_*`` ini keys."""
    options.add_options(parser)


def pytest_configure(config: pytest.Config) -> None:
    """Register the marker and resolve the settings (bad values: UsageError)."""
    config.addinivalue_line("markers", SIGNATURE)
    run = state.RunState(settings=options.resolve(config),
                         is_worker=hasattr(config, "workerinput"),
                         cache_dir=state.cache_dir(config))
    config.stash[STATE] = run
    if run.settings.cluster is not None:   # reached now, not in the first test
        import pytest_cpsprop.session as glue
        glue.connect(run)
    if not run.is_worker:
        config.pluginmanager.register(_Recorder(run), "cpsprop-recorder")


def pytest_report_header(config: pytest.Config) -> str:
    """Plugin version, seed, budget profile and STL backend."""
    return state.header(config.stash[STATE])


class InvalidStlTest(pytest.Collector):
    """Stands in for a test whose stl marker is malformed: collecting it fails."""

    def __init__(self, *, message: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.message = message

    def collect(self):
        raise self.CollectError(self.message)


@pytest.hookimpl(wrapper=True)
def pytest_pycollect_makeitem(collector, name, obj):
    """Check each stl marker at collection; a bad one is a collection error."""
    result = yield
    if result is None:
        return result
    items = result if isinstance(result, list) else [result]
    checked = []
    for item in items:
        if isinstance(item, pytest.Function) and item.get_closest_marker("stl") is not None:
            import pytest_cpsprop.session as glue  # the first stl test loads the pipeline
            try:
                spec = glue.spec_for(item)
            except CpsError as exc:
                item = InvalidStlTest.from_parent(
                    collector, name=item.name, message=f"{item.nodeid}: {exc}")
            else:
                if spec is not None:
                    item.stash[SPEC] = spec
        checked.append(item)
    return checked if isinstance(result, list) else checked[0]


@pytest.fixture(autouse=True)
def _cpsprop_check(request: pytest.FixtureRequest):
    """Run the property check of an stl test during its setup.

    Setup is where a bad system or a crashing simulator belongs: it makes the
    test an error, while a violated property fails the call phase.
    """
    spec = request.node.stash.get(SPEC, None)
    if spec is None:
        return None
    import pytest_cpsprop.report as report
    import pytest_cpsprop.session as glue
    checked = glue.run_check_for(request, spec, request.config.stash[STATE])
    request.node.stash[CHECKED] = checked
    if checked.error is not None:
        raise CheckError(report.error_message(checked.result, checked.error))
    glue.warn_problems(checked)
    return checked.result


@pytest.fixture
def cps_result(request: pytest.FixtureRequest, _cpsprop_check):
    """The :class:`~pytest_cpsprop.results.CpsResult` of this stl test."""
    if _cpsprop_check is None:
        raise pytest.UsageError(
            f"{request.node.nodeid}: the cps_result fixture needs @pytest.mark.stl")
    return _cpsprop_check


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item):
    """Fail a violated stl test before its body runs; otherwise run the body."""
    checked = item.stash.get(CHECKED, None)
    if checked is not None:
        import pytest_cpsprop.report as report
        import pytest_cpsprop.session as glue
        item.user_properties.extend(report.junit_properties(checked.result))
        failure = glue.failure_for(checked.result)
        if failure is not None:
            raise failure
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call):
    """Show our messages without tracebacks; attach results to the teardown report."""
    report = yield
    if call.excinfo is not None and isinstance(
            call.excinfo.value, (PropertyViolation, CheckError)) \
            and not hasattr(report, "wasxfail"):
        report.longrepr = str(call.excinfo.value)
    if call.when == "teardown":
        checked = item.stash.get(CHECKED, None)
        if checked is not None:
            report.__dict__[REPORT_KEY] = {"result": checked.result.to_dict(),
                                           "entries": checked.entries,
                                           "margins": checked.margins,
                                           "notes": list(checked.notes)}
    return report


class _Recorder:
    """Controller-side collection of results (registered by pytest_configure)."""

    def __init__(self, run: state.RunState) -> None:
        self.state = run

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        """Keep the outcome of each test; the result of each stl test, and
        write its store entries."""
        state.record_outcome(self.state, report)
        data = report.__dict__.get(REPORT_KEY)   # on an stl test's teardown report
        if data:
            import pytest_cpsprop.session as glue
            glue.record_result(self.state, data)


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    """The ``cpsprop`` section: one row per stl test, and every counterexample."""
    run = config.stash[STATE]
    if run.results or run.notes:   # else there is nothing to show
        import pytest_cpsprop.session as glue
        glue.terminal_summary(terminalreporter, run)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Stop the full-model workers; write the JSON report, once, on the controller."""
    run = session.config.stash.get(STATE, None)
    if run is None:
        return
    run.close()
    if run.writes_report:
        import pytest_cpsprop.report as report
        report.write_session_report(run, session)


def pytest_unconfigure(config: pytest.Config) -> None:
    """After the summary: the error of a JSON report that could not be written."""
    if STATE in config.stash:
        state.report_failure(config.stash[STATE])
