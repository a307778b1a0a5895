"""The benchmark command runs end to end at a tiny size (a smoke test, not a measurement).

It runs as the user runs it, in its own process: that also keeps the SWIG types of the
``Clothoids`` wheel (a benchmark anchor) out of the test process.
"""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_all_quick_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "eval", "bench", "all", "--quick", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert set(report) == {"clothoid", "controllers", "env", "tracks", "sweep"}
    clothoid = report["clothoid"]
    assert "pyclothoids" in clothoid["anchors"]
    for st in clothoid["sets"]:
        assert st["us_per_solve"]["ours"]["g2"] > 0
    names = [row["controller"] for row in report["controllers"]["rows"]]
    assert {"clothoid", "pure-pursuit", "stanley"} <= set(names)
    assert "lane-keeping-v0" in proc.stdout and "Clothoids" in proc.stdout
    assert not list(tmp_path.glob("*.tmp"))


def test_bench_tracks_quick_puts_ours_beside_the_method_of_before(tmp_path):
    out = tmp_path / "tracks.json"
    proc = subprocess.run([sys.executable, "-m", "eval", "bench", "tracks", "--quick", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())["tracks"]["rows"]
    assert [r["points"] for r in rows] == [300, 2500]  # below and above EXACT_GCV_MAX_POINTS
    assert rows[0]["identical"] and rows[0]["anchor_s"] > 0  # below it, the same code as before
    assert not rows[1]["identical"] and rows[1]["max_dx_m"] < 0.01  # above it, close to it
    assert all(r["ours_s"] > 0 and r["samples"] > 1 for r in rows)
    assert "method of before" in proc.stdout
