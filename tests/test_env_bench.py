"""The env benchmark command runs (a smoke run on a tiny size; it is not a timed test)."""
from eval import bench_env


def test_bench_env_quick_runs():
    result = bench_env.run(quick=True)
    assert len(result["rows"]) == 3 and result["ratio"] > 0
    table = bench_env.format_table(result)
    assert "lane-following-v0" in table and "lane-keeping-v0" in table and "ratio" in table
