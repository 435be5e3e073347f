"""Command-line options, their ini twins, and the resolved settings of a run.

Every option ``--cps-x`` has an ini key ``cps_x`` with the same help text. A
value is taken from the command line if given, else from the ini file, else
the default, and a bad value is a ``pytest.UsageError`` that names the option
and where the value came from.

Each default is written once, in :data:`OPTIONS`; the fields of
:class:`Settings` take theirs from that table.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pytest

from .extras import BACKENDS, CMAES_HINT, RTAMT_HINT, SEARCHES, cmaes_installed, rtamt_problem

#: the --cps-store value that turns the store off
NO_STORE = "none"


@dataclass(frozen=True)
class Option:
    name: str            # without the leading dashes, e.g. "cps-full"
    help: str
    kind: str            # "bool" | "int" | "float" | "path" | "choice" | "backend" | "search"
                         # | "address"
    default: Any = None
    metavar: str | None = None
    minimum: float | None = None
    choices: tuple[str, ...] = ()
    maximum: float | None = None

    @property
    def ini(self) -> str:
        return self.name.replace("-", "_")

    @property
    def dest(self) -> str:
        return self.ini

    @property
    def setting(self) -> str:
        """The name of the :class:`Settings` field, e.g. ``full``."""
        return self.ini[len("cps_"):]

    @property
    def setting_default(self) -> Any:
        """The default as a :class:`Settings` value (a path option's as a ``Path``)."""
        if self.kind == "path" and self.default is not None:
            return Path(self.default)
        return self.default


OPTIONS = (
    Option("cps-full", "nightly mode: bigger search budgets, and a conformance sample "
           "run on the full model wherever the surrogate says 'satisfied'", "bool", False),
    Option("cps-max-examples", "surrogate examples per stl test; overrides every "
           "marker's max_examples (default: the marker's, else 100)", "int", None,
           "N", minimum=1),
    Option("cps-seed", "seed of every search (default 0); the same seed and the same "
           "test selection reproduce the same search", "int", 0, "N", minimum=0),
    Option("cps-no-escalate", "do not run surrogate counterexamples on the full model "
           "(full verdict 'skipped')", "bool", False),
    Option("cps-report", "write a JSON report of every stl test to PATH", "path", None,
           "PATH"),
    Option("cps-artifacts", "write traces (CSV, NPZ), configurations (YAML) and plots "
           "of every counterexample, and campaign figures, under DIR", "path", None, "DIR"),
    Option("cps-store", "directory of the counterexample store, relative to the rootdir; "
           "'none': no store (nothing replayed, nothing written: each run searches from "
           "its seed alone)", "path", ".cpsprop/store", "DIR"),
    Option("cps-stl-backend", "STL evaluator: auto or numpy (the plugin's own engine, "
           "which evaluates every operator), or rtamt (the reference; needs the extra "
           "pytest-cpsprop[rtamt], Python < 3.13)", "backend", "auto", "NAME",
           choices=BACKENDS),
    Option("cps-full-timeout", "wall-clock seconds one full-model run may take (> 0, at "
           "most a million: about 11 days)", "float", 300.0, "SECONDS", minimum=0.001,
           maximum=1e6),
    Option("cps-conformance", "configurations in the --cps-full conformance sample "
           "(boundary-biased and random)", "int", 20, "N", minimum=0),
    Option("cps-full-factor", "budget multiplier under --cps-full", "int", 5, "N",
           minimum=1),
    Option("cps-escalate-budget", "near misses per stl test (configurations the surrogate "
           "satisfies by less than its transference margin) that may be escalated to the "
           "full model, lowest robustness first (default 3; times cps_full_factor under "
           "--cps-full)", "int", 3, "N", minimum=0),
    Option("cps-margin", "transference margin: a surrogate 'satisfied' counts only when "
           "its robustness exceeds it; overrides every marker's margin and the margin "
           "learned from full runs (default: learned)", "float", None, "RHO", minimum=0.0),
    Option("cps-lock-timeout", "seconds a run waits for another process's lock on the "
           "store before it gives up on writing (its counterexamples are still reported)",
           "float", 60.0, "SECONDS", minimum=0.0, maximum=1e6),
    Option("cps-full-inprocess", "run the full model in the pytest process instead of an "
           "isolated worker process (for a debugger; a crash or a hang in the full model "
           "then takes the session with it)", "bool", False),
    Option("cps-no-shrink", "do not shrink counterexamples: every search stops at its "
           "first violation, as found (for benchmarks that count simulations to the "
           "first falsification)", "bool", False),
    Option("cps-horizon", "a property whose future horizon reaches past the System's "
           "duration: 'extend' runs on by the horizon, so every window the property opens "
           "in the mission is complete (the default: a truncated window can turn a verdict "
           "either way); 'truncate' stops at the duration and judges cut windows on what "
           "exists (rtamt's and ARCH-COMP's finite-trace reading)", "choice", "extend",
           "MODE", choices=("extend", "truncate")),
    Option("cps-search", "search of the surrogate: auto (CMA-ES from 13 free numeric "
           "parameters on, where it is installed, else hypothesis), hypothesis (Hypothesis "
           "with robustness descent), cmaes (Hypothesis's exploration, then CMA-ES with "
           "restarts; needs the extra pytest-cpsprop[cmaes]) or random (uniform sampling, "
           "the baseline); overrides every marker's search", "search", "auto", "NAME",
           choices=SEARCHES),
    Option("cps-campaign", "campaign mode: run N surrogate examples per stl test past "
           "the first violation, collect the distinct violations, and write the table "
           "and the margin-space figure (also when interrupted)", "int", None, "N",
           minimum=1),
    Option("cps-workers", "full-model runs at once, each in its own isolated worker "
           "process: conformance samples, near misses and campaign escalations of a test "
           "run N at a time (N >= 2: a large store's replays too), with "
           "the same results as one at a time (default 1: one "
           "worker process, the full model being the heaviest code in the session)",
           "int", 1, "N", minimum=1, maximum=1024),
    Option("cps-cluster", "send full-model runs to the Dask distributed scheduler at "
           "ADDRESS (e.g. tcp://host:8786), with the same results as a local run; "
           "needs the extra pytest-cpsprop[dask] and the same environment on every "
           "worker (docs/scale.md)", "address", None, "ADDRESS"),
)

# The default of every setting, by Settings field name: the one place the
# dataclass below takes its defaults from.
_DEFAULTS: dict[str, Any] = {opt.setting: opt.setting_default for opt in OPTIONS}


def add_options(parser: pytest.Parser) -> None:
    group = parser.getgroup("cpsprop", "property-scoped testing of cyber-physical systems")
    for opt in OPTIONS:
        flag = "--" + opt.name
        if opt.kind == "bool":
            group.addoption(flag, action="store_true", default=None, dest=opt.dest,
                            help=opt.help)
            parser.addini(opt.ini, opt.help, type="bool", default=opt.default)
        else:
            group.addoption(flag, action="store", default=None, dest=opt.dest,
                            metavar=opt.metavar, help=opt.help)
            parser.addini(opt.ini, opt.help, default=None)


@dataclass(frozen=True)
class Settings:
    """The resolved options of one run (the defaults are those of the options).

    One field per option (``--cps-max-examples`` is ``max_examples``), its
    default taken from :data:`OPTIONS`.
    """

    full: bool = _DEFAULTS["full"]
    max_examples: int | None = _DEFAULTS["max_examples"]
    seed: int = _DEFAULTS["seed"]
    no_escalate: bool = _DEFAULTS["no_escalate"]
    report: Path | None = _DEFAULTS["report"]
    artifacts: Path | None = _DEFAULTS["artifacts"]
    store: Path | None = _DEFAULTS["store"]   # None: --cps-store=none
    stl_backend: str = _DEFAULTS["stl_backend"]
    full_timeout: float = _DEFAULTS["full_timeout"]
    escalate_budget: int = _DEFAULTS["escalate_budget"]
    margin: float | None = _DEFAULTS["margin"]
    full_inprocess: bool = _DEFAULTS["full_inprocess"]
    lock_timeout: float = _DEFAULTS["lock_timeout"]
    conformance: int = _DEFAULTS["conformance"]
    full_factor: int = _DEFAULTS["full_factor"]
    campaign: int | None = _DEFAULTS["campaign"]
    no_shrink: bool = _DEFAULTS["no_shrink"]
    horizon: str = _DEFAULTS["horizon"]
    search: str = _DEFAULTS["search"]
    workers: int = _DEFAULTS["workers"]
    cluster: str | None = _DEFAULTS["cluster"]
    cli: frozenset[str] = frozenset()   # options given on the command line (their dests)

    def pick(self, name: str, marker_value: Any) -> Any:
        """Precedence for a value a marker can also set: command line, then the
        marker, then the ini file, then the default."""
        if f"cps_{name}" in self.cli or marker_value is None:
            return getattr(self, name)
        return marker_value

    @property
    def profile(self) -> str:
        return "full" if self.full else "default"


def _check_fields() -> None:
    """An option without a field, or a field without an option, is a bug here:
    resolve would fail on it, or its default would be written outside the table."""
    names = {f.name for f in fields(Settings)} - {"cli"}
    if names != set(_DEFAULTS):
        raise RuntimeError(f"pytest_cpsprop.options: Settings fields without an option: "
                           f"{sorted(names - set(_DEFAULTS))}; options without a field: "
                           f"{sorted(set(_DEFAULTS) - names)}")


_check_fields()


def resolve(config: pytest.Config) -> Settings:
    values = {opt.dest: _value(config, opt) for opt in OPTIONS}
    cli = frozenset(o.dest for o in OPTIONS if config.getoption(o.dest) is not None)
    root = Path(config.rootpath)
    if isinstance(values["cps_store"], str) and values["cps_store"].lower() == NO_STORE:
        values["cps_store"] = None
    for key in ("report", "artifacts", "store"):
        name = "cps_" + key
        if values[name] is not None:
            values[name] = (root / values[name]) if not Path(values[name]).is_absolute() \
                else Path(values[name])
    _check_paths(values)
    _check_executor(values)
    return Settings(cli=cli, **{o.setting: values[o.dest] for o in OPTIONS})


def _value(config: pytest.Config, opt: Option) -> Any:
    raw = config.getoption(opt.dest)
    source = f"--{opt.name}"
    if raw is None:
        raw = _ini(config, opt)
        source = f"ini option {opt.ini} (in {config.inipath})" if config.inipath \
            else f"ini option {opt.ini}"
        if raw is None or raw == "" or raw == []:
            return opt.default
    if opt.kind == "bool":
        return bool(raw)
    return _CONVERT[opt.kind](opt, raw, source)


def _ini(config: pytest.Config, opt: Option) -> Any:
    """An ini value; pytest's own conversion of a bool, with the option and
    the file named when it fails."""
    try:
        return config.getini(opt.ini)
    except (ValueError, pytest.UsageError) as exc:   # pytest 9 raises the latter
        where = f" (in {config.inipath})" if config.inipath else ""
        raise pytest.UsageError(f"ini option {opt.ini}{where}: expected true or false, "
                                f"{exc}") from None


def _check_paths(values: dict[str, Any]) -> None:
    """Where the run will write must be writable, or the run stops now, before
    any counterexample is found that it could not write. (A store that exists
    but is read-only may be meant for replay alone: only a file there stops.)"""
    for dest, flag, want_dir in (("cps_report", "--cps-report", False),
                                 ("cps_artifacts", "--cps-artifacts", True),
                                 ("cps_store", "--cps-store", True)):
        path = values[dest]
        if path is None:
            continue
        if want_dir and path.exists() and not path.is_dir():
            raise pytest.UsageError(f"{flag}: {path} is a file; it must name a directory")
        if not want_dir and path.is_dir():
            raise pytest.UsageError(f"{flag}: {path} is a directory; it must name a file")
        if dest == "cps_store":
            continue
        ancestor = path if want_dir else path.parent
        while not ancestor.exists() and ancestor != ancestor.parent:
            ancestor = ancestor.parent
        if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
            raise pytest.UsageError(f"{flag}: cannot write {path}: {ancestor} is not a "
                                    f"writable directory")


def _check_executor(values: dict[str, Any]) -> None:
    """Where full runs go is one choice: in-process, N local workers, or a cluster."""
    workers, cluster = values["cps_workers"], values["cps_cluster"]
    if cluster is not None and workers > 1:
        raise pytest.UsageError(f"--cps-cluster={cluster} and --cps-workers={workers}: "
                                f"choose one (the cluster's workers run the full model)")
    if values["cps_full_inprocess"] and (cluster is not None or workers > 1):
        where = f"--cps-cluster={cluster}" if cluster is not None else \
            f"--cps-workers={workers}"
        raise pytest.UsageError(f"--cps-full-inprocess and {where}: choose one (in-process "
                                f"runs are one at a time, in the pytest process)")


#: the schemes of a Dask scheduler's address
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def _address(opt: Option, raw: Any, source: str) -> str:
    """A scheduler address: ``[scheme://]host:port``."""
    value = str(raw).strip()
    scheme, sep, rest = value.rpartition("://")
    if not value or (sep and scheme not in SCHEMES) or not (rest or value).strip(":"):
        raise pytest.UsageError(f"{source}: expected a Dask scheduler address such as "
                                f"tcp://host:8786 (schemes {', '.join(SCHEMES)}), "
                                f"got {raw!r}")
    return value


_Converter = Callable[[Option, Any, str], Any]


def _number(cast: Callable[[str], Any], word: str) -> _Converter:
    def convert(opt: Option, raw: Any, source: str) -> Any:
        try:
            value = cast(str(raw).strip())
        except ValueError:
            raise pytest.UsageError(
                f"{source}: expected {word}, got {raw!r}") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise pytest.UsageError(f"{source}: expected a finite number, got {raw!r}")
        if opt.minimum is not None and value < opt.minimum:
            raise pytest.UsageError(
                f"{source}: must be at least {opt.minimum:g}, got {raw!r}")
        if opt.maximum is not None and value > opt.maximum:
            raise pytest.UsageError(
                f"{source}: must be at most {opt.maximum:g}, got {raw!r}")
        return value
    return convert


def _choice(opt: Option, raw: Any, source: str) -> str:
    value = str(raw).strip()
    if value not in opt.choices:
        raise pytest.UsageError(
            f"{source}: must be one of {', '.join(opt.choices)}, got {raw!r}")
    return value


def _search(opt: Option, raw: Any, source: str) -> str:
    """A search choice; ``cmaes`` only where the package is installed."""
    value = _choice(opt, raw, source)
    if value == "cmaes" and not cmaes_installed():
        raise pytest.UsageError(f"{source}: {CMAES_HINT}")
    return value


def _backend(opt: Option, raw: Any, source: str) -> str:
    """A backend choice; ``rtamt`` only where rtamt can be imported."""
    value = _choice(opt, raw, source)
    if value == "rtamt":
        problem = rtamt_problem()
        if problem is not None:
            raise pytest.UsageError(f"{source}: the rtamt backend cannot be used: {problem}; "
                                    f"{RTAMT_HINT}")
    return value


def _path(opt: Option, raw: Any, source: str) -> str:
    value = str(raw).strip()
    if not value:
        raise pytest.UsageError(f"{source}: expected a path, got an empty value")
    return value


_CONVERT: dict[str, _Converter] = {
    "int": _number(int, "an integer"),
    "float": _number(float, "a number"),
    "choice": _choice,
    "search": _search,
    "backend": _backend,
    "path": _path,
    "address": _address,
}
