"""The sweep command: grids, model mismatch, resumability, failures, determinism across executors,
the tidy runs.csv, Ray, bad input (exit 2 before any run) and the sweep benchmark's smoke run.

Runs are short: Stanley (and two tiny test controllers of this file) on the first few metres of the
``straight`` track (``time_limit_factor`` cuts the episode), starting beside the path so the errors
are not zero.
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("envs.lane_following", reason="the env is not built yet")

import agents.base
from agents import Controller, register_controller
from eval import executor, metrics, runner, sweep
from eval.plan import plan_comparison
from eval.__main__ import main

ROOT = Path(__file__).resolve().parents[1]
SHORT = {"time_limit_factor": 0.03, "initial_lateral_offset_m": 0.3}
BASE = dict(tracks=["straight"], speeds_kph=[20.0], overrides=SHORT)
TIMING = {"mean_cycle_time_s", "run_s", "cpu_s"}
SHORT_ARGS = ["--track", "straight", "--speeds", "20", "--set", "time_limit_factor=0.03",
              "--set", "initial_lateral_offset_m=0.3", "--no-progress"]


class _Raises(Controller):
    """Raises on its first cycle (test only): every run of it fails."""

    name = "test-raises"

    def act(self, state, observation=None):
        raise RuntimeError("test controller failure")


class _DelayLimited(Controller):
    """A learned-model stand-in whose model supports comm_delay_s up to 0.1 s only (test only)."""

    name = "test-delay-limited"
    config_range = {"comm_delay_s": (0.0, 0.1)}

    def __init__(self, gain: float = 0.5) -> None:
        super().__init__()
        self.gain = gain

    def act(self, state, observation=None):
        p = self.project(state.x, state.y, state.heading)
        return self.params.steering_ratio * (-self.gain * p.lateral_error - p.yaw_error)


class _KillsWorker(Controller):
    """Kills its own process on its first cycle (test only): a worker dying mid-run."""

    name = "test-kills-worker"

    def act(self, state, observation=None):
        import os
        import signal
        os.kill(os.getpid(), signal.SIGKILL)


@pytest.fixture(scope="module", autouse=True)
def _test_controllers():
    """Register the test controllers for this module only, before any (forked) worker starts."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(agents.base, "_REGISTRY", dict(agents.base._REGISTRY))
        register_controller("test-raises", _Raises)
        register_controller("test-delay-limited", _DelayLimited)
        register_controller("test-kills-worker", _KillsWorker)
        yield


def _plan(grid, controllers=("stanley",), seeds=(0,), **kw):
    return sweep.plan_sweep(grid, controllers=list(controllers), seeds=list(seeds), **{**BASE, **kw})


def _numbers(rows):
    """The rows without their wall-clock fields, keyed by run id."""
    return {r["run_id"]: {k: v for k, v in r.items() if k not in TIMING} for r in rows}


# -- grids ------------------------------------------------------------------------------------------
def test_ranges_are_inclusive_and_free_of_float_error():
    assert sweep.parse_range("0:0.3:0.05") == [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
    assert sweep.parse_range("0:1:0.1")[-1] == 1.0 and len(sweep.parse_range("0:1:0.1")) == 11
    assert sweep.parse_range("1:5:2") == [1, 3, 5] and all(isinstance(v, int) for v in sweep.parse_range("1:5:2"))
    assert sweep.parse_range("0.1:0.1:0.05") == [0.1]


def test_grid_lists_json_lists_and_controller_params():
    assert sweep.parse_grid("position_noise_std=0,0.02").values == (0, 0.02)
    assert sweep.parse_grid("comm_delay_s=0:0.1:0.05").values == (0.0, 0.05, 0.1)
    axis = sweep.parse_grid("preview_offsets_m=[[1,2],[1,2,4]]")
    assert axis.values == ([1, 2], [1, 2, 4]) and axis.controller is None
    axis = sweep.parse_grid("clothoid.t1=None,0.05,0.05")
    assert (axis.controller, axis.param, axis.values) == ("clothoid", "t1", (None, 0.05))


@pytest.mark.parametrize("grid, message", [
    ("comm_delay_s=", "empty --grid"),
    ("no_such_key=1,2", "unknown config key 'no_such_key'"),
    ("comm_delay_s=0:0.3:-0.1", "step must be > 0"),
    ("comm_delay_s=0.3:0:0.1", "is below lo"),
    ("comm_delay_s=a:b:0.1", "is not a number"),
    ("comm_delay_s=0,-0.1", "comm_delay_s"),           # outside the schema's bounds
    ("comm_delay_s=0,0.005", "whole number of simulation steps"),  # a point the env refuses
    ("position_noise_std=0,,0.1", "empty value"),
    ("dynamics=kinematic,bicycle", "dynamics"),
    ("track=paper,straight", "use --track"),
    ("stanley.no_such_param=1", "has no parameter 'no_such_param'; its parameters: gain, softening"),
    ("stanley.gain=-1,1", "stanley.gain=-1"),
    ("clothoid.t1=0.1", "controller 'clothoid' is not swept"),
])
def test_bad_grids_exit_2_before_anything_runs(tmp_path, capsys, grid, message):
    out = tmp_path / "sweep"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--grid", grid, "--controllers", "stanley", "--out", str(out), *SHORT_ARGS])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    # each grid is within its 100000 values; their product is not: refused before any run is listed
    (["--grid", "comm_delay_s=0:0.3:0.00001", "--grid", "position_noise_std=0:0.1:0.00001"],
     "the sweep has 300040001 runs (1 tracks x 1 speeds x 300040001 grid points x 1 controller settings x 1 seeds)"),
    (["--grid", "comm_delay_s=0,0.1", "--seeds", "100000000"], "--seeds must be in [1, 100000], got 100000000"),
    (["--grid", "comm_delay_s=0,0.1", "--seeds", "0"], "--seeds must be in [1, 100000], got 0"),
    (["--grid", "comm_delay_s=0,0.1", "--jobs", "100000"], "--jobs 100000: at most"),
    (["--grid", "comm_delay_s=0,0.1", "--jobs", "100000", "--executor", "ray"], "--jobs 100000: at most"),
    (["--grid", "comm_delay_s=0,0.1", "--executor", "ray", "--connect-timeout", "nan"], "--connect-timeout must be in (0, 3600]"),
    (["--grid", "comm_delay_s=0,0.1", "--executor", "ray", "--connect-timeout", "inf"], "--connect-timeout must be in"),
    (["--grid", "comm_delay_s=0,0.1", "--executor", "ray", "--connect-timeout", "-5"], "got -5.0"),
])
def test_a_sweep_too_large_to_list_exits_2_at_once(tmp_path, capsys, argv, message):
    out = tmp_path / "sweep"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", *argv, "--controllers", "stanley", "--out", str(out), *SHORT_ARGS])
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(ValueError, match=r"more than 100000 seeds; at most 100000"):
        plan_comparison(["paper"], seeds=range(100_001))
    assert plan_comparison(["straight"], seeds=(s for s in (3, 1, 3))).seeds == [3, 1]  # a generator, once


def test_a_csv_track_is_hashed_once_per_plan_not_once_per_run(tmp_path, monkeypatch):
    track = tmp_path / "t.csv"
    track.write_text("0,0\n50,0\n100,0\n")
    read = []
    real = sweep.sha256_file
    monkeypatch.setattr(sweep, "sha256_file", lambda p: read.append(p) or real(p))
    runs = _plan(["comm_delay_s=0,0.05,0.1"], tracks=[str(track)], seeds=(0, 1)).runs
    assert len(runs) == 6 and len({r.run_id for r in runs}) == 6 and len(read) == 1
    assert runs[0].run_id == sweep.run_id(runs[0].controller, dict(runs[0].controller_kwargs), runs[0].track_label,
                                          runs[0].track, runs[0].speed_kph, runs[0].seed, runs[0].overrides)
    track.write_text("0,0\n50,0\n100,1\n")  # another content: another hash, other run ids
    again = _plan(["comm_delay_s=0,0.05,0.1"], tracks=[str(track)], seeds=(0, 1)).runs
    assert sweep.describe(again[0])["track_spec"]["sha256"] != sweep.describe(runs[0])["track_spec"]["sha256"]
    assert not {r.run_id for r in again} & {r.run_id for r in runs}


def test_check_jobs_takes_integers_up_to_four_per_cpu():
    import os

    cpus = os.cpu_count() or 1
    assert executor.check_jobs(0) == cpus and executor.check_jobs(-1) == cpus and executor.check_jobs(np.int64(2)) == 2
    assert executor.check_jobs(4 * cpus) == 4 * cpus
    for bad, says in ((4 * cpus + 1, "at most"), (True, "must be an integer"), (2.5, "must be an integer"),
                      (float("nan"), "must be an integer")):
        with pytest.raises(ValueError, match=says):
            executor.check_jobs(bad)


def test_an_unknown_set_key_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--grid", "comm_delay_s=0,0.1", "--set", "no_such_key=1", "--controllers", "stanley",
              "--out", str(tmp_path / "s"), *SHORT_ARGS])
    assert exc.value.code == 2 and "no_such_key" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_a_key_swept_twice_or_also_set_is_refused():
    with pytest.raises(ValueError, match="given twice"):
        _plan(["comm_delay_s=0", "comm_delay_s=0.1"])
    with pytest.raises(ValueError, match="both swept"):
        _plan(["time_limit_factor=0.02,0.03"])


def test_config_range_refuses_values_the_model_does_not_support(tmp_path, capsys):
    assert agents.base.Controller.config_range == {}
    assert len(_plan(["comm_delay_s=0,0.1"], controllers=["stanley", "test-delay-limited"]).runs) == 4
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--grid", "comm_delay_s=0,0.2", "--controllers", "stanley", "test-delay-limited",
              "--out", str(tmp_path / "s"), *SHORT_ARGS])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "comm_delay_s=0.2" in err and "[0, 0.1]" in err and "'test-delay-limited'" in err
    assert not (tmp_path / "s").exists()


def test_a_grid_that_changes_a_learned_models_observation_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--grid", "preview_offsets_m=[[1,2,4,6,8,10,12,15,20,25]]", "--controllers", "bc",
              "--out", str(tmp_path / "s"), *SHORT_ARGS])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "'bc' model reads observations of shape (59,), the env gives (63,)" in err
    assert not (tmp_path / "s").exists()
    with pytest.raises(SystemExit) as exc:  # beyond the delays the observation covers
        main(["sweep", "--grid", "comm_delay_s=0.1,0.6", "--controllers", "bc", "--out", str(tmp_path / "t"),
              *SHORT_ARGS])
    assert exc.value.code == 2


def test_controller_param_grid_applies_to_its_controller_only(tmp_path):
    plan = _plan(["comm_delay_s=0,0.1", "test-delay-limited.gain=0.2,1.0"],
                 controllers=["stanley", "test-delay-limited"])
    per = {}
    for r in plan.runs:
        per.setdefault(r.controller, []).append(r)
    assert len(per["stanley"]) == 2 and len(per["test-delay-limited"]) == 4
    assert {r.controller_kwargs for r in per["test-delay-limited"]} == {(("gain", 0.2),), (("gain", 1.0),)}
    assert all("test-delay-limited.gain" not in r.point for r in per["stanley"])
    result = sweep.run_sweep(plan, tmp_path / "s", jobs=1, figures=True, progress=False)
    rows = {(r["controller"], r["comm_delay_s"], r.get("test-delay-limited.gain")): r for r in result.rows}
    # the parameter reaches the controller: another gain, other numbers
    assert rows[("test-delay-limited", 0.0, 1.0)]["rms_lateral_m"] != rows[("test-delay-limited", 0.0, 0.2)]["rms_lateral_m"]
    figures = json.loads((result.report / "sweep.json").read_text())["figures"]
    assert any(f.startswith("figures/comm_delay_s__straight_20kph") for f in figures)
    assert any(f.startswith("figures/test-delay-limited.gain__") for f in figures)


# -- resumability -------------------------------------------------------------------------------------
def test_rerun_computes_nothing_and_an_extended_grid_only_the_new_points(tmp_path):
    out = tmp_path / "s"
    first = sweep.run_sweep(_plan(["comm_delay_s=0,0.1"], seeds=[0, 1]), out, jobs=1, figures=False, progress=False)
    assert (first.computed, first.reused) == (4, 0)
    again = sweep.run_sweep(_plan(["comm_delay_s=0,0.1"], seeds=[0, 1]), out, jobs=1, figures=False, progress=False)
    assert (again.computed, again.reused) == (0, 4)
    assert _numbers(again.rows) == _numbers(first.rows) and [r["run_s"] for r in again.rows] == [
        r["run_s"] for r in first.rows]  # read back, not recomputed
    wider = sweep.run_sweep(_plan(["comm_delay_s=0:0.2:0.1"], seeds=[0, 1]), out, jobs=1, figures=False,
                            progress=False)
    assert (wider.computed, wider.reused) == (2, 4)
    assert len(list((out / "runs").glob("*.json"))) == 6


def test_an_interrupted_sweep_keeps_finished_runs_and_the_old_report(tmp_path, monkeypatch):
    out = tmp_path / "s"
    sweep.run_sweep(_plan(["comm_delay_s=0"]), out, jobs=1, figures=False, progress=False)
    report_before = (out / "report" / "runs.csv").read_text()
    calls = []
    real_put = sweep.Store.put

    def put(self, record):
        if len(calls) == 2:
            raise KeyboardInterrupt  # Ctrl-C while the third run's result arrives
        calls.append(record["id"])
        real_put(self, record)

    monkeypatch.setattr(sweep.Store, "put", put)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(_plan(["comm_delay_s=0:0.3:0.1"]), out, jobs=1, figures=False, progress=False)
    monkeypatch.undo()
    assert len(list((out / "runs").glob("*.json"))) == 3  # the first sweep's run and two more
    assert (out / "report" / "runs.csv").read_text() == report_before  # the old report, whole
    resumed = sweep.run_sweep(_plan(["comm_delay_s=0:0.3:0.1"]), out, jobs=1, figures=False, progress=False)
    assert (resumed.computed, resumed.reused) == (1, 3)


def test_a_killed_write_never_leaves_a_result_that_looks_whole(tmp_path):
    out = tmp_path / "s"
    plan = _plan(["comm_delay_s=0,0.1"])
    sweep.run_sweep(plan, out, jobs=1, figures=False, progress=False)
    victim = out / "runs" / f"{plan.runs[0].run_id}.json"
    text = victim.read_text()
    victim.write_text(text[: len(text) // 2])  # torn by something outside the atomic writer
    stale = out / "runs" / f".{plan.runs[1].run_id}.json.999999999.abc123.tmp"  # a writer killed before its rename
    stale.write_text(text[:10])
    again = sweep.run_sweep(plan, out, jobs=1, figures=False, progress=False)
    assert (again.computed, again.reused) == (1, 1)
    assert json.loads(victim.read_text())["status"] == "ok"
    assert not stale.exists()


# -- failures ---------------------------------------------------------------------------------------
def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["sweep", "--grid", "comm_delay_s=0,0.1", "--controllers", "test-raises", "stanley",
                 "--jobs", "1", "--out", str(out), "--no-figures", *SHORT_ARGS])
    assert code == 1
    err = capsys.readouterr().err
    assert "2 failed" in err and "test controller failure" in err
    failed = [json.loads(p.read_text()) for p in (out / "failed").glob("*.json")]
    assert len(failed) == 2 and all("RuntimeError: test controller failure" in f["error"] for f in failed)
    assert all("Traceback" in f["traceback"] for f in failed)
    import pandas as pd
    df = pd.read_csv(out / "report" / "runs.csv")
    assert sorted(df["status"]) == ["failed", "failed", "ok", "ok"]
    assert df.loc[df.status == "failed", "max_lateral_m"].isna().all()
    assert df.loc[df.status == "ok", "max_lateral_m"].notna().all()
    meta = json.loads((out / "report" / "sweep.json").read_text())
    assert meta["failed_total"] == 2 and meta["ok"] == 2
    # the next sweep retries the failed runs only
    code = main(["sweep", "--grid", "comm_delay_s=0,0.1", "--controllers", "test-raises", "stanley",
                 "--jobs", "1", "--out", str(out), "--no-figures", *SHORT_ARGS])
    assert code == 1 and "2 computed, 2 reused" in capsys.readouterr().err


def test_a_killed_worker_ends_the_sweep_with_an_error_not_a_hang(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["sweep", "--grid", "comm_delay_s=0:0.3:0.1", "--controllers", "stanley", "test-kills-worker",
                 "--jobs", "2", "--out", str(out), "--no-figures", *SHORT_ARGS])
    assert code == 1
    assert "a worker process died" in capsys.readouterr().err
    assert not (out / "report").exists()  # no report that looks whole
    for p in (out / "runs").glob("*.json"):  # what was stored is whole
        assert json.loads(p.read_text())["status"] == "ok"


# -- determinism, env reuse, output format -----------------------------------------------------------
def test_a_reused_env_gives_the_numbers_of_a_fresh_one():
    cfg = {**SHORT, "position_noise_std": 0.05}
    env = executor.cached_env("straight", 20.0, cfg)
    runner.run_episode("stanley", "straight", 20.0, seed=1, overrides=cfg, env=env)  # dirty it
    assert executor.cached_env("straight", 20.0, dict(cfg)) is env
    reused = runner.run_episode("stanley", "straight", 20.0, seed=0, overrides=cfg, env=env)
    fresh = runner.run_episode("stanley", "straight", 20.0, seed=0, overrides=cfg)
    for name in metrics.METRIC_NAMES:
        if name not in metrics.TIMING_METRICS:
            assert reused.row[name] == fresh.row[name] or (math.isnan(reused.row[name]) and math.isnan(fresh.row[name]))
    np.testing.assert_array_equal(reused.trace["lateral_error"], fresh.trace["lateral_error"])


@pytest.fixture(scope="module")
def serial_and_parallel(tmp_path_factory):
    grid = ["position_noise_std=0,0.05", "comm_delay_s=0,0.1"]
    root = tmp_path_factory.mktemp("det")
    serial = sweep.run_sweep(_plan(grid, seeds=[0, 1]), root / "serial", jobs=1, figures=False, progress=False)
    parallel = sweep.run_sweep(_plan(grid, seeds=[0, 1]), root / "parallel", jobs=2, figures=False, progress=False)
    return serial, parallel


def test_serial_and_parallel_give_the_same_numbers(serial_and_parallel):
    serial, parallel = serial_and_parallel
    assert serial.computed == parallel.computed == 8
    assert _numbers(serial.rows) == _numbers(parallel.rows)
    noisy = [r for r in serial.rows if r["position_noise_std"] == 0.05]
    assert len({r["rms_lateral_m"] for r in noisy}) > 1  # the seeds differ through the noise


def test_runs_csv_is_tidy_and_pandas_reads_it_as_it_is(serial_and_parallel):
    import pandas as pd

    serial, _ = serial_and_parallel
    df = pd.read_csv(serial.report / "runs.csv")
    assert len(df) == 8
    for col in ("run_id", "status", "controller", "track", "speed_kph", "seed", "position_noise_std",
                "comm_delay_s", "time_limit_factor", "initial_lateral_offset_m", *metrics.METRIC_NAMES):
        assert col in df.columns
    assert list(df.columns) == sweep.columns(_plan(["position_noise_std=0,0.05", "comm_delay_s=0,0.1"]))
    assert df["comm_delay_s"].dtype.kind == "f" and df["max_lateral_m"].dtype.kind == "f"
    assert set(df["comm_delay_s"]) == {0.0, 0.1} and (df["status"] == "ok").all()
    if (serial.report / "runs.parquet").exists():
        pq = pd.read_parquet(serial.report / "runs.parquet")
        assert list(pq.columns) == list(df.columns)
        np.testing.assert_allclose(pq["rms_lateral_m"], df["rms_lateral_m"])
    assert not list(serial.report.parent.glob(".report.*"))  # no staging folder left behind


# -- Ray ----------------------------------------------------------------------------------------------
def test_ray_gives_the_numbers_of_the_local_executor(serial_and_parallel, tmp_path):
    ray = pytest.importorskip("ray")
    serial, _ = serial_and_parallel
    try:
        on_ray = sweep.run_sweep(_plan(["position_noise_std=0,0.05", "comm_delay_s=0,0.1"], seeds=[0, 1]),
                                 tmp_path / "ray", executor="ray", jobs=2, batch=3, figures=False, progress=False)
    finally:
        ray.shutdown()
    assert on_ray.computed == 8
    assert _numbers(on_ray.rows) == _numbers(serial.rows)


@pytest.mark.parametrize("address", ["127.0.0.1:1", "10.255.255.1:6379"])
def test_an_unreachable_ray_address_is_an_error_not_a_hang(tmp_path, address):
    pytest.importorskip("ray")
    proc = subprocess.run([sys.executable, "-m", "eval", "sweep", "--grid", "comm_delay_s=0", "--controllers",
                           "stanley", "--executor", "ray", "--address", address, "--connect-timeout", "2",
                           "--out", str(tmp_path / "s"), *SHORT_ARGS],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    # refused at once, or (where a proxy accepts any connection) no Ray answer within the timeout
    assert f"{address!r} within 2 s" in proc.stderr
    assert not (tmp_path / "s").exists()


# -- the benchmark ------------------------------------------------------------------------------------
def test_bench_sweep_quick_runs(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "eval", "bench", "sweep", "--quick", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())["sweep"]
    names = [r["executor"] for r in report["rows"]]
    assert names[:2] == ["serial loop (anchor)", "local, 1 worker"] and "local, 2 workers" in names
    assert all(r["runs"] == report["runs"] for r in report["rows"])
    assert "goal" in proc.stdout and "overhead" in proc.stdout
    assert report["projection"] and all(p["wall_s"] > 0 for p in report["projection"])


def test_a_retrained_model_is_a_new_run(tmp_path):
    import shutil

    from agents.learned import model_paths
    from eval.sweep import run_id

    for k in (0, 1):
        for src in model_paths("bc", k):
            shutil.copy(src, tmp_path / f"m{k}{src.suffix}")
    spec = ("double-lane-change", "double-lane-change", 20.0, 0, {})
    first = run_id("bc", {"model_path": str(tmp_path / "m0.pt")}, *spec)
    assert first == run_id("bc", {"model_path": str(tmp_path / "m0.pt")}, *spec)
    shutil.copy(tmp_path / "m1.pt", tmp_path / "m0.pt")  # the same path, other weights
    assert run_id("bc", {"model_path": str(tmp_path / "m0.pt")}, *spec) != first
    assert run_id("bc", {"seed": 0}, *spec) != run_id("bc", {"seed": 1}, *spec)
    assert run_id("clothoid", {}, *spec) == run_id("clothoid", {}, *spec)
