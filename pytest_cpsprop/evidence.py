"""What a check leaves behind for a person: a counterexample's files, a campaign's table.

The drawing and file formats are ``artifacts.py``'s; this module decides what
to write for one test: the counterexample's configuration, its surrogate
trace (re-run recording every signal) and the full model's trace when it
ran, and the plot of both; for a campaign, one row per run and the
margin-space figure. matplotlib is optional: without it the plots are
skipped and a note says how to get them.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest_cpsprop.artifacts as A

from .component import Trace
from .harness import Harness
from .modes import mode_names
from .space import Float, Int, Signal

PLOTS_NOTE = "plots skipped: matplotlib is not installed (pip install 'pytest-cpsprop[plots]')"


@dataclass
class Written:
    """Files written, and notes for the summary (a plot that could not be drawn)."""

    files: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def counterexample(harness: Harness, root: Path, nodeid: str, header: str, formula: str,
                   config: dict[str, Any], full_trace: Trace | None) -> Written:
    """The files of one counterexample under ``root``."""
    out = Written()
    where = A.folder(root, nodeid)
    out.files.append(A.write_config(where / "counterexample.yaml", harness.complete(config),
                                    header=header))
    runs = []
    for label, trace in (("surrogate", harness.run(config, everything=True)),
                         ("full", full_trace)):
        if trace is None:
            continue
        j = harness.oracle.judge(trace)
        rho = j.body if j.body is not None else j.signal
        out.files += A.write_trace(where / label, trace, rho,
                                   labels=mode_names(harness.system.components))
        runs.append((label, trace, rho, j.first_violation_s))
    if A.have_matplotlib():
        out.files += A.plot_counterexample(where / "counterexample.png", formula,
                                           plotted(harness), runs)
    else:
        out.notes.append(PLOTS_NOTE)
    return out


def plotted(harness: Harness) -> list[str]:
    """The signals a counterexample's plot shows: the property's, then the
    input signals (``Signal`` parameters) the slice runs, beside them."""
    shown = list(harness.slice.property_signals)
    inputs = [p.name for p in harness.system.space.params
              if isinstance(p, Signal) and p.name in harness.slice.params]
    return shown + [s for s in inputs if s not in shown]


def campaign(harness: Harness, root: Path, nodeid: str, title: str,
             points: list[dict[str, Any]]) -> Written:
    """A campaign's table (one row per run) and, with two numeric axes, its
    margin-space figure."""
    out = Written()
    system = harness.system
    where = A.folder(root, nodeid)
    margins = list(system.margins)
    table = where / "campaign.csv"
    params = list(system.space.names)
    with open(table, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["run", "violated", "robustness", *margins, *params])
        for i, p in enumerate(points):
            writer.writerow([i + 1, int(p["violated"]), f"{p['robustness']:.9g}",
                             *(f"{p[m]:.9g}" for m in margins),
                             *(p["config"][k] for k in params)])
    out.files.append(str(table))
    axes = margins or [p for p in harness.slice.params
                       if isinstance(system.space[p], (Float, Int))][:2]
    if len(axes) < 2 or not points:
        return out
    if not A.have_matplotlib():
        out.notes.append(PLOTS_NOTE)
        return out
    for p in points:
        for n in axes:
            p.setdefault(n, p["config"].get(n))
    out.files.append(A.plot_margins(where / "margins.png", points, axes[:2], title))
    return out
