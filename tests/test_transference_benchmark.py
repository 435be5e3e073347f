"""The held-out margin sample of ``benchmarks/transference.py``, small: the
plugin's final verdicts never call a configuration satisfied that the full
model violates (exhaustive: it runs PyBullet on every configuration)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.exhaustive
def test_no_dangerous_verdict_on_the_quick_held_out_sample(tmp_path):
    out = tmp_path / "t.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "transference.py"),
                           "--quick", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert set(report["controllers"]) == {"flawed", "patched"}
    for name, c in report["controllers"].items():
        families = c["families"]
        assert set(families) == {"band_edges", "battery_threshold", "corners", "uniform"}
        assert sum(f["configs"] for f in families.values()) > 10, name
        assert c["dangerous"] == 0, (name, families)
    # the flawed controller's sample holds configurations the full model violates
    assert sum(f["full_violated"] for f in report["controllers"]["flawed"]["families"]
               .values()) > 0
