"""What a person reads: failure messages, the terminal summary, the JSON report.

Everything here works from plain :class:`~pytest_cpsprop.results.CpsResult`
data, so the same code serves a serial run and an xdist controller that only
received results on reports.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

import pytest_cpsprop.results as R

from . import __version__
from .failures import CheckError
from .outcomes import HEADLINES, Kind
from .results import plain

if TYPE_CHECKING:  # pragma: no cover
    from .state import RunState

SCHEMA_VERSION = 1


def _num(v: float | None, fmt: str = ".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, fmt)


def _secs(seconds: float, unit: bool = True) -> str:
    """Seconds with three significant digits: 0.00412, 0.271, 12.4."""
    text = f"{seconds:.3g}" if seconds < 100 else f"{seconds:.0f}"
    return text + (" s" if unit else "")


def config_yaml(config: dict[str, Any], indent: str = "    ") -> str:
    import yaml

    text = yaml.safe_dump(plain(config), sort_keys=False, default_flow_style=False)
    return "\n".join(indent + line for line in text.rstrip().splitlines())


def verdict_line(label: str, v: R.Verdict | None) -> str:
    if v is None:
        return f"  {label:<10} -"
    parts = [f"  {label:<10} {v.verdict}"]
    if v.robustness is not None:
        parts.append(f"robustness {_num(v.robustness)}")
    if v.first_violation_s is not None:
        parts.append(f"first violation at t={v.first_violation_s:.2f} s")
    if v.modes:
        parts.append("in " + ", ".join(f"{m} {name}" for m, name in sorted(v.modes.items())))
    parts.append(f"({_secs(v.seconds)})")
    line = "  ".join(parts)
    if v.reason:
        line += f"\n  {'':<10} {v.reason}"
    return line


def failure_message(res: R.CpsResult, *, store_path: str | None = None) -> str:
    """The message of a failing stl test: what failed, where, and what to do."""
    lines = [f"cpsprop: {HEADLINES.get(res.outcome, res.outcome)}",
             f"  property:  {res.formula}"]
    if res.slice:
        lines.append(f"  {res.slice.line}")
    sur = res.surrogate
    if sur is not None:
        lines.append(verdict_line("surrogate", sur) + f"  [{res.examples} examples]")
    lines.append(verdict_line("full", res.full))
    if res.transference:
        t = res.transference
        misses = "near miss" if t["escalated"] == 1 else "near misses"
        lines.append(f"  transference: {t['line']}; {t['escalated']} {misses} escalated "
                     f"(budget {t['budget']}), {t['undecided']} left within the margin")
    if res.counterexample is not None:
        how = "worst of the campaign" if res.campaign else \
            "a near miss the full model violates" if res.missed else (
            "from the store" if sur is not None and sur.reason.startswith("stored")
            else "found by the conformance sample" if sur is not None
            and sur.reason.startswith("found by the conformance") else "shrunk")
        lines.append(f"  counterexample ({how}; YAML to paste into a replay or the store):")
        lines.append(config_yaml(res.counterexample))
    if res.agreement:
        a = res.agreement
        lines.append(f"  conformance: {a['agree']}/{a['configs']} configurations agree")
        adv = a.get("adversarial")
        if adv and adv["configs"]:
            lines.append(f"  adversarial: {adv['agree']}/{adv['could_disagree']} agree of the "
                         f"{adv['could_disagree']} of {adv['configs']} configurations that "
                         f"could disagree (boundary, near misses, near guards)")
        for row in a.get("missed", [])[:3]:
            lines.append(f"    missed: full robustness {_num(row['full'])}, surrogate "
                         f"{_num(row['surrogate'])} at")
            lines.append(config_yaml(row["config"], indent="      "))
    for keys, status in replay_groups(res.replays):
        lines.append(f"  replayed stored {keys}: {status}")
    if store_path:
        lines.append(f"  stored in: {store_path}")
    for path in res.artifacts:
        lines.append(f"  artifact: {path}")
    lines.append(f"  reproduce: pytest '{res.nodeid}' {reproduce_flags(res)}")
    return "\n".join(lines)


def reproduce_flags(res: R.CpsResult) -> str:
    """The options that make a new run search exactly as this one did."""
    flags = [f"--cps-seed={res.seed}"]  # with the same --cps-max-examples, if one was given
    if res.campaign:
        flags.append(f"--cps-campaign={res.budget}")
    if res.profile == "full":
        flags.append("--cps-full")
    return " ".join(flags)


def error_message(res: R.CpsResult, cause: BaseException) -> str:
    head = str(cause) if isinstance(cause, CheckError) else f"{type(cause).__name__}: {cause}"
    lines = [f"cpsprop: {head}", f"  property:  {res.formula}"]
    if res.slice:
        lines.append(f"  {res.slice.line}")
    config = getattr(cause, "config", None)
    if config:
        lines.append("  configuration (kept in the store as a crash entry):")
        lines.append(config_yaml(config))
    return "\n".join(lines)


def summary_rows(results: Iterable[R.CpsResult]) -> list[str]:
    """One row per stl test, for the ``cpsprop`` terminal summary section."""
    rows = [f"{'test':<48} {'examples':>8} {'surrogate':>10} {'full':>15} "
            f"{'agree':>7} {'t_sur':>7} {'t_full':>7}"]
    for r in results:
        name = r.nodeid if len(r.nodeid) <= 48 else "..." + r.nodeid[-45:]
        sur = "error" if r.error else (r.surrogate.verdict if r.surrogate else "-")
        full = r.full.verdict if r.full else "-"
        agree = "-"
        if r.agreement and r.agreement.get("configs"):
            agree = f"{r.agreement['agree']}/{r.agreement['configs']}"
        t_sur = _secs(r.surrogate.seconds, unit=False) if r.surrogate else "-"
        t_full = _secs(r.full.seconds, unit=False) if r.full else "-"
        rows.append(f"{name:<48} {r.examples:>8} {sur:>10} {full:>15} {agree:>7} "
                    f"{t_sur:>7} {t_full:>7}")
    return rows


#: how many keys (of replays) or files (of the store) a summary line names
#: before it counts the rest
NAMED = 3


def replay_groups(replays: Iterable[R.Replay]) -> list[tuple[str, str]]:
    """The replays of one test, one ``(keys, status)`` per status (in order of
    first appearance), naming the first few keys and counting the rest, so a
    store of thousands of entries gives a line per status, not per entry."""
    by_status: dict[str, list[str]] = {}
    for rp in replays:
        by_status.setdefault(str(rp.status), []).append(rp.key)
    groups = []
    for status, keys in by_status.items():
        named = ", ".join(keys[:NAMED])
        if len(keys) > NAMED:
            named += f" and {len(keys) - NAMED} more ({len(keys)} entries)"
        groups.append((named, status))
    return groups


def replay_lines(results: Iterable[R.CpsResult]) -> list[str]:
    """The stored counterexamples replayed this run, and what they did: a line
    per test and status (every replay is in the JSON report)."""
    return [f"replayed stored {keys} of {r.nodeid}: {status}"
            for r in results for keys, status in replay_groups(r.replays)]


def campaign_lines(results: Iterable[R.CpsResult]) -> list[str]:
    """The campaigns of this run: per test, its runs, distinct violations, how
    many of them the full model confirmed, and the violation rate."""
    campaigns = [(r, r.campaign) for r in results if r.campaign]
    if not campaigns:
        return []
    out = [f"{'campaign':<48} {'runs':>6} {'distinct violations':>20} {'confirmed':>10} "
           f"{'rate':>7}"]
    for r, c in campaigns:
        name = r.nodeid if len(r.nodeid) <= 48 else "..." + r.nodeid[-45:]
        flag = " (interrupted)" if c["interrupted"] else ""
        confirmed = c.get("confirmed", "-")   # reports of earlier releases lack it
        out.append(f"{name:<48} {c['runs']:>6} {c['violations']:>20} {confirmed:>10} "
                   f"{c['rate']:>7.1%}{flag}")
    return out


def store_lines(with_entries: Iterable[str], written: Iterable[str | Path]) -> list[str]:
    """The store files of this run: each one that holds a counterexample of a
    test, then those rewritten for learned guard margins alone (passing
    tests' transference records), named up to ``NAMED`` and counted
    beyond: every one is a change to review and commit."""
    named = sorted(set(with_entries))
    out = [f"store: {path}" for path in named]
    margins = sorted({str(p) for p in written} - set(named))
    if len(margins) > NAMED:
        folders = sorted({str(Path(p).parent) for p in margins})
        out.append(f"store: learned margins rewritten in {len(margins)} more files under "
                   f"{', '.join(folders)}")
    else:
        out += [f"store: {path} (learned margins)" for path in margins]
    return out


def counterexample_blocks(results: Iterable[R.CpsResult]) -> list[str]:
    """Details of every violation, also for tests that are expected to fail."""
    out = []
    for r in results:
        if r.violated or r.outcome in (Kind.MISSED_VIOLATION, Kind.UNDECIDED):
            out.append(f"{r.nodeid}")
            out.append(failure_message(r))
    return out


def json_document(results: Iterable[R.CpsResult], *, settings: Any, version: str,
                  outcomes: dict[str, str]) -> dict[str, Any]:
    tests = []
    for r in results:
        d = r.to_dict()
        tests.append({
            "nodeid": r.nodeid,
            "outcome": outcomes.get(r.nodeid, "unknown"),
            "kind": r.outcome,
            "property": r.formula,
            "name": d.get("name"),
            "system": r.system,
            "slice": d["slice"],
            "examples": r.examples,
            "first_violation_run": r.first_violation_run,
            "search_runs": r.search_runs,
            "shrink_runs": r.shrink_runs,
            "full_runs": r.full_runs,
            "horizon": r.horizon,
            "run_seconds": r.run_seconds,
            "surrogate": d["surrogate"],
            "full": d["full"],
            "counterexample": d["counterexample"],
            "agreement": _agreement(r.agreement),
            "campaign": r.campaign,
            "transference": d["transference"],
            "replays": d["replays"],
            "distinct": d["distinct"],
            "seed": r.seed,
            "test_seed": r.test_seed,
            "backend": r.backend,
            "error": r.error or None,
            "artifacts": r.artifacts,
        })
    return {
        "schema": "pytest-cpsprop/report",
        "schema_version": SCHEMA_VERSION,
        "plugin_version": version,
        "seed": settings.seed,
        "profile": settings.profile,
        "stl_backend": settings.stl_backend,
        "tests": tests,
    }


def _agreement(a: dict[str, Any] | None) -> dict[str, Any] | None:
    if not a:
        return None
    out = {"configs": a["configs"], "agree": a["agree"], "rate": a["rate"],
           "missed": len(a.get("missed", []))}
    if a.get("adversarial") is not None:
        out["adversarial"] = a["adversarial"]
    return out


def write_json(path: Path, doc: dict[str, Any]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide the report from a CI group
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=2, default=_default)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:   # a full disk leaves no half-written temporary behind
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _default(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {value!r}")


def junit_properties(res: R.CpsResult) -> list[tuple[str, Any]]:
    props = [("cps_property", res.formula), ("cps_examples", res.examples),
             ("cps_kind", res.outcome)]
    if res.surrogate:
        props += [("cps_surrogate_verdict", res.surrogate.verdict),
                  ("cps_surrogate_robustness", _num(res.surrogate.robustness, ".6g"))]
    if res.full:
        props += [("cps_full_verdict", res.full.verdict),
                  ("cps_full_robustness", _num(res.full.robustness, ".6g"))]
    if res.slice:
        props.append(("cps_slice", res.slice.line))
    # plain strings: user properties travel on reports (xdist's serializer)
    return [(name, plain(value)) for name, value in props]


def write_session_report(state: RunState, session: pytest.Session) -> None:
    """Write the JSON report of a session (``state.writes_report``: once, on
    the controller; an empty one when no stl test ran, without the pipeline).

    A report that cannot be written (the start-up checks passed, then the
    disk filled or the directory went) must not hide what the run found: the
    error is kept for ``state.report_failure``, after the failures and the
    summary, and the exit status is made non-zero if it was not.
    """
    path = state.settings.report
    if path is None:
        return
    doc = json_document(state.results, settings=state.settings, version=__version__,
                         outcomes=state.outcomes)
    try:
        write_json(path, doc)
    except OSError as exc:
        state.report_error = (f"cpsprop: could not write the JSON report "
                              f"{path} (--cps-report): "
                              f"{type(exc).__name__}: {exc}; the results above are "
                              f"complete, the report file is not written")
        if session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.INTERNAL_ERROR
