"""The benchmark command runs end to end at a tiny size (a smoke test, not a measurement)."""
import json

from eval.__main__ import main


def test_bench_all_quick_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "all", "--quick", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report) == {"clothoid", "controllers", "env"}
    clothoid = report["clothoid"]
    assert "pyclothoids" in clothoid["anchors"]
    for st in clothoid["sets"]:
        assert st["us_per_solve"]["ours"]["g2"] > 0
    names = [row["controller"] for row in report["controllers"]["rows"]]
    assert {"clothoid", "pure-pursuit", "stanley"} <= set(names)
    printed = capsys.readouterr().out
    assert "lane-keeping-v0" in printed and "Clothoids" in printed
