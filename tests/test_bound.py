"""The offline optimal-control bound (eval/bound.py): it replays, it caches, it fails loudly."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import agents.base
from agents.base import register_controller
from agents.replay import ReplayController
from eval import bound
from eval.__main__ import main as eval_main
from eval.runner import run_episode

ROOT = Path(__file__).resolve().parents[1]

# A short road: 10 m straight, a right arc of radius 8 m over 50 degrees, 10 m straight (~27 m).
# At 15 km/h the speed profile slows for the arc, so the rounds have speeds to settle.
_phi = np.linspace(0.0, math.radians(50.0), 30)
_end = np.array([10.0 + 8.0 * math.sin(_phi[-1]), -8.0 * (1.0 - math.cos(_phi[-1]))])
_dir = np.array([math.cos(_phi[-1]), -math.sin(_phi[-1])])
SHORT = np.vstack([np.c_[np.linspace(0.0, 10.0, 21)[:-1], np.zeros(20)],
                   np.c_[10.0 + 8.0 * np.sin(_phi), -8.0 * (1.0 - np.cos(_phi))][:-1],
                   _end + 0.5 * np.arange(21)[:, None] * _dir])
SPEED = 15.0


@pytest.fixture(scope="module")
def short_bound():
    return bound.compute_bound("short", SHORT, SPEED, {}, "rms")


def test_bound_replays_within_1_mm(short_bound):
    res = short_bound
    assert res.agreement_m <= bound.AGREEMENT_TOL_M
    assert res.completed
    # a fresh replay through the real env gives the bound's figures
    rep = bound.replay(bound.full_env_config(SHORT, SPEED), res.commands)
    assert rep.completed
    assert rep.figures["max_lateral_m"] == pytest.approx(res.figures["max_lateral_m"], abs=1e-12)
    assert abs(rep.figures["max_lateral_m"] - res.optimizer_figures["max_lateral_m"]) <= 1e-3
    assert len(res.rounds) >= 2  # the speeds moved after round 0 and were re-solved
    # it is a real bound: far below what the paper's controller reaches on the same road
    clothoid = run_episode("clothoid", SHORT, SPEED, track_label="short").row
    assert res.figures["rms_lateral_m"] < 0.5 * clothoid["rms_lateral_m"]


def test_replay_controller_reproduces_the_figures(short_bound, monkeypatch):
    """The bound's commands, replayed as a controller through the comparison's own run loop."""
    monkeypatch.setattr(agents.base, "_REGISTRY", dict(agents.base._REGISTRY))
    register_controller("replay", ReplayController)
    row = run_episode("replay", SHORT, SPEED, track_label="short", controller_kwargs={"commands": short_bound.commands}).row
    assert row["completed"]
    for key in ("max_lateral_m", "rms_lateral_m", "max_yaw_rad", "rms_yaw_rad"):
        assert row[key] == pytest.approx(short_bound.figures[key], rel=1e-9, abs=1e-12), key


def test_cache_round_trip_and_key(short_bound, tmp_path):
    path = bound.save_bound(short_bound, tmp_path)
    assert path.exists() and not list(tmp_path.glob("*.tmp"))
    found = bound.lookup_bound("any label", SHORT, SPEED, {}, "rms", directory=tmp_path)
    assert found is not None and found["key"] == short_bound.key
    assert found["figures"]["max_lateral_m"] == short_bound.figures["max_lateral_m"]
    # another config, speed or objective is another bound
    assert bound.lookup_bound("short", SHORT, SPEED, {"steer_time_constant_s": 0.25}, "rms", directory=tmp_path) is None
    assert bound.lookup_bound("short", SHORT, SPEED + 1.0, {}, "rms", directory=tmp_path) is None
    assert bound.lookup_bound("short", SHORT, SPEED, {}, "max", directory=tmp_path) is None
    # a full config with the defaults is the same key as no overrides
    full = bound.full_env_config(SHORT, SPEED)
    assert bound.bound_key(SHORT, SPEED, full) == bound.bound_key(SHORT, SPEED, {})


def test_a_redrawn_road_keys_by_its_seed_and_its_road_keys():
    """A bound on a redrawn road (``random``, ``corners``) is keyed by the road the env draws: its reset
    seed and the config keys that shape it (radii, bends, survey noise), so that no other road's bound
    is served for it."""
    for track in ("random", "corners"):
        key = bound.bound_key(track, SPEED, {}, "rms", seed=1)
        assert key == bound.bound_key(track, SPEED, {}, "rms", seed=1)
        assert key != bound.bound_key(track, SPEED, {}, "rms", seed=2)
        for change in ({"random_bends": False}, {"random_survey_noise_m": 0.02},
                       {"random_min_radius_m": 5.8, "random_max_radius_m": 6.2}):
            same_road = track == "corners" and "random_bends" in change  # bends do not apply to corners
            assert (key == bound.bound_key(track, SPEED, change, "rms", seed=1)) == same_road, (track, change)
    assert bound.bound_key("random", SPEED, {}, "rms", seed=1) != bound.bound_key("corners", SPEED, {}, "rms", seed=1)


def test_no_bound_is_served_for_a_randomized_plant():
    """A bound solves one plant; with ``randomize`` the run's plant (and a redrawn road) differs per
    episode, so the committed bound of the default plant is not served for it, and none is solved."""
    assert bound.lookup_bound("paper", "paper", 10.0, {}, "rms") is not None
    randomized = {"randomize": {"comm_delay_s": [0.2, 0.2]}}
    assert bound.lookup_bound("paper", "paper", 10.0, randomized, "rms") is None
    with pytest.raises(ValueError, match="the bound models randomize=None only"):
        bound.check_bound_config(randomized)


def test_committed_bounds_are_found_without_casadi():
    """The comparison reads the committed cache without casadi (and without solving)."""
    code = ("import sys; sys.modules['casadi'] = None\n"
            "from eval.bound import lookup_bound\n"
            "import json\n"
            "out = {f'{t} {v}': lookup_bound(t, t, v, {}, 'rms') for t in ('paper', 'double-lane-change') "
            "for v in (10.0, 15.0, 20.0)}\n"
            "print(json.dumps({k: (None if r is None else r['figures']['max_lateral_m']) for k, r in out.items()}))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    missing = [k for k, v in found.items() if v is None]
    assert not missing, f"no committed bound for {missing}: run python -m eval bound --track paper double-lane-change"
    assert 0.005 < found["paper 10.0"] < 0.05


def test_solver_failure_is_a_failure_not_a_bound(tmp_path, monkeypatch, capsys):
    with pytest.raises(bound.BoundError, match="IPOPT did not solve"):
        bound.compute_bound("short", SHORT, SPEED, {}, "rms", max_iter=1)
    # and the CLI says so, exits 1 and caches nothing
    csv = tmp_path / "short.csv"
    np.savetxt(csv, SHORT, delimiter=",", header="x_m,y_m", comments="")
    cache = tmp_path / "cache"
    rc = eval_main(["bound", "--track", str(csv), "--speeds", str(SPEED), "--max-iter", "1",
                    "--cache-dir", str(cache), "--quiet"])
    assert rc == 1
    assert "FAILED" in capsys.readouterr().out
    assert not list(cache.glob("*.json"))


@pytest.mark.parametrize("argv", [
    ["--speeds", "0"],
    ["--speeds", "fast"],
    ["--track", "no-such-track"],
    ["--objective", "mean"],
    ["--set", "dynamics=dynamic"],
    ["--set", "no_such_key=1"],
    ["--set", "policy_frequency=50"],
    ["--set", "speed_limit_kph=30"],
    ["--max-rounds", "0"],
    ["--max-rounds", "1000000000"],
    ["--max-iter", "1000000000"],
    ["--max-cpu-time", "1e12"],
    ["--max-cpu-time", "nan"],
    ["--max-iter", "1" + "0" * 400],  # past a float: refused, not an OverflowError
    ["--speeds", "20", "10", "--set", "initial_speed_kph=15"],  # bad only at the second speed
])
def test_bad_arguments_exit_2_before_solving(argv, monkeypatch, capsys):
    def must_not_solve(*args, **kwargs):
        raise AssertionError("a bound was solved despite a bad argument")

    monkeypatch.setattr(bound, "compute_bound", must_not_solve)
    monkeypatch.setattr(bound, "solve_ocp", must_not_solve)
    with pytest.raises(SystemExit) as exc:
        eval_main(["bound", *argv])
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


def test_multiples_checks_its_results_file_and_names_each_model_seed(tmp_path, capsys):
    from eval import metrics

    row = {"controller": "bc", "model_seed": 1, "track": "paper", "speed_kph": 10.0, "seed": 0, "completed": True,
           "outcome": "completed", **{m: 0.01 for m in metrics.METRIC_NAMES}}
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"rows": [row, {**row, "model_seed": 2, "max_lateral_m": None}], "meta": {}}))
    eval_main(["bound", "--multiples", str(good)])
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| paper")]
    assert [line.split(" | ")[3] for line in lines] == ["1", "2"] and lines[1].split(" | ")[5] == "–"
    for bad_row, says in (({**row, "rms_lateral_m": float("nan")}, "rms_lateral_m is nan"),
                          ({**row, "speed_kph": "10"}, "speed_kph is '10'"), ("x", "row 0 lacks every field")):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({"rows": [bad_row], "meta": {}}))
        with pytest.raises(SystemExit) as exc:
            eval_main(["bound", "--multiples", str(bad)])
        assert exc.value.code == 2 and says in capsys.readouterr().err


def test_the_solver_limits_are_bounded_and_named():
    bound.check_solver_limits(50, 100_000, 3600.0)
    bound.check_solver_limits(np.int64(6), np.int32(300), np.float32(120.0))
    for args, says in (((51, 300, 120.0), r"max_rounds must be an integer in \[1, 50\], got 51"),
                       ((6, 2.5, 120.0), "max_iter must be an integer"),
                       ((6, 300.0, 120.0), "max_iter must be an integer"), ((True, 300, 120.0), "max_rounds"),
                       ((6, 300, float("nan")), r"max_cpu_time_s must be a number in \[0.001, 3600\], got nan")):
        with pytest.raises(ValueError, match=says):
            bound.check_solver_limits(*args)
    with pytest.raises(ValueError, match="--max-iter must be an integer"):
        bound.check_solver_limits(6, 0, 120.0, names=("--max-rounds", "--max-iter", "--max-cpu-time"))
    with pytest.raises(ValueError, match="max_rounds must be"):
        bound.compute_bound("paper", "paper", 15.0, max_rounds=0)


def test_bad_arguments_exit_2_on_the_command_line():
    proc = subprocess.run([sys.executable, "-m", "eval", "bound", "--speeds", "-5"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "bad speed" in proc.stderr


def test_committed_bound_replays_to_its_figures():
    """The cached commands (as the env applied them) reproduce the cached figures through the env."""
    cached = bound.lookup_bound("paper", "paper", 10.0, {}, "rms")
    assert cached is not None
    commands = bound.bound_commands(cached)
    assert commands.size == cached["steps"]
    rep = bound.replay(bound.full_env_config("paper", 10.0), commands)
    assert rep.completed
    for key in ("max_lateral_m", "rms_lateral_m", "max_yaw_rad", "rms_yaw_rad"):
        assert rep.figures[key] == pytest.approx(cached["figures"][key], rel=1e-12, abs=1e-15), key
