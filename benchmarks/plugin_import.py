"""What loading the plugin costs, in this tree and in another, alternately.

Usage::

    python benchmarks/plugin_import.py SRC [--rounds N]

``plugin_overhead`` times whole pytest sessions, whose wall time a machine
shared with other work moves by more than the plugin costs. This script
measures the plugin's load alone: in a fresh interpreter for each tree in
turn, ``rounds`` times, the CPU seconds (``time.process_time``) of
``import pytest_cpsprop.plugin`` after ``import pytest`` (which pytest
pays in every session), and, in another, ``python -X importtime``'s
cumulative microseconds for ``pytest_cpsprop.plugin`` (pytest's own import
inside). SRC is a source tree of the project (``git archive REV | tar -x -C
SRC``); each tree is put first on ``PYTHONPATH``. Prints the medians of
each tree and their ratios.

Bytecode: with ``PYTHONDONTWRITEBYTECODE`` set, each import compiles the
plugin's modules from source; unset it to measure them from cached bytecode,
as an ordinary installation loads them (the first round writes the caches).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PROBE = ("import time, pytest\n"
         "started = time.process_time()\n"
         "import pytest_cpsprop.plugin\n"
         "print(time.process_time() - started, pytest_cpsprop.plugin.__file__)")


def _env(tree: Path) -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(tree), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path}


def load_cpu(tree: Path) -> float:
    """CPU seconds of loading the plugin of ``tree`` after pytest."""
    out = subprocess.run([sys.executable, "-c", PROBE], env=_env(tree), cwd=tree,
                         capture_output=True, text=True, check=True).stdout.split()
    if not Path(out[1]).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"{tree}: imported the plugin from {out[1]}")
    return float(out[0])


def importtime(tree: Path) -> float:
    """``-X importtime``'s cumulative seconds for the plugin module of ``tree``."""
    err = subprocess.run([sys.executable, "-X", "importtime", "-c",
                          "import pytest_cpsprop.plugin"], env=_env(tree), cwd=tree,
                         capture_output=True, text=True, check=True).stderr
    found = re.search(r"\|\s*(\d+) \| pytest_cpsprop\.plugin$", err, re.MULTILINE)
    if found is None:
        raise RuntimeError(f"{tree}: no importtime line for pytest_cpsprop.plugin")
    return int(found.group(1)) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", type=Path, help="the other source tree")
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    trees = {"here": ROOT, "src": args.src.resolve()}
    cpu: dict[str, list[float]] = {name: [] for name in trees}
    cumulative: dict[str, list[float]] = {name: [] for name in trees}
    for i in range(args.rounds):   # alternately, rotating which goes first
        order = list(trees) if i % 2 == 0 else list(trees)[::-1]
        for name in order:
            cpu[name].append(load_cpu(trees[name]))
            cumulative[name].append(importtime(trees[name]))
    med = {name: (statistics.median(cpu[name]), statistics.median(cumulative[name]))
           for name in trees}
    for name, tree in trees.items():
        print(f"{name:>4} {tree}: plugin load after pytest {med[name][0] * 1e3:.1f} ms CPU "
              f"(min {min(cpu[name]) * 1e3:.1f}); importtime cumulative "
              f"{med[name][1] * 1e3:.1f} ms (medians of {args.rounds})")
    print(f"here / src: load {med['here'][0] / med['src'][0]:.3f}, importtime "
          f"{med['here'][1] / med['src'][1]:.3f}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
