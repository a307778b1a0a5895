"""train/: expert demos (format, determinism, atomic write), BC + PPO (trains, saves, loads in
PPOController, drives the env, deterministic for a seed), and the errors users meet.

Everything is tiny: short demo episodes on the double-lane-change track, one BC epoch, a few hundred
PPO steps with a small n_steps.
"""
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym

import agents.base
import agents.ppo
import envs  # noqa: F401
from agents import make_controller
from agents.base import ready_controllers
from agents.ppo import PPOController
from eval import plan, runner
from train import demos as demos_mod
from train import ppo as ppo_mod
from train.__main__ import main as train_main

ENV_ID = "envs:lane-following-v0"
DEMO_KW = dict(episodes=2, track="double-lane-change", speeds_kph=(20.0, 15.0), seed=3, noise=0.05, max_steps=150)


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.npz"
    demos_mod.save_demos(path, demos_mod.collect_demos(**DEMO_KW))
    return path


def _tiny_config(demos_file, out, seed=0):
    return ppo_mod.TrainConfig(timesteps=128, bc_epochs=1, demos=str(demos_file), n_envs=2, seed=seed, out=str(out),
                               n_steps=32, batch_size=32, n_epochs=1, eval_speeds_kph=(),
                               dagger_rounds=1, dagger_episodes=2, dagger_bc_epochs=1, demo_max_steps=50)


@pytest.fixture(scope="module")
def tiny_models(demos_file, tmp_path_factory):
    """Two models trained with the same seed (for the determinism test), and their sidecars."""
    d = tmp_path_factory.mktemp("models")
    out = []
    for name in ("a", "b"):
        sidecar = ppo_mod.train(_tiny_config(demos_file, d / f"{name}.zip"), command="test", log=lambda s: None)
        out.append((d / f"{name}.zip", sidecar))
    return out


# -- demonstrations -------------------------------------------------------------------------------
def test_demos_file_loads_with_the_right_shapes(demos_file):
    d = demos_mod.load_demos(demos_file)
    n = len(d["observations"])
    obs_dim = gym.make(ENV_ID).observation_space.shape[0]
    assert d["observations"].shape == (n, obs_dim) and d["observations"].dtype == np.float32
    assert d["actions"].shape == d["executed_actions"].shape == (n, 1)
    assert d["rewards"].shape == d["terminations"].shape == d["truncations"].shape == (n,)
    assert d["episode_lengths"].tolist() == [150, 150] and d["final_observations"].shape == (2, obs_dim)
    assert d["episode_speed_kph"].tolist() == [20.0, 15.0] and d["episode_seeds"].tolist() == [3, 4]
    ends = np.cumsum(d["episode_lengths"]) - 1
    done = d["terminations"] | d["truncations"]
    assert done[ends].all() and done.sum() == 2  # cut by max_steps: truncated, not terminated
    assert np.all(np.abs(d["actions"]) <= 1) and not np.array_equal(d["actions"], d["executed_actions"])
    meta = d["metadata"]
    assert meta["format"] == demos_mod.FORMAT and meta["expert"] == "clothoid" and meta["seed"] == 3
    assert len(meta["observation_layout"]) == obs_dim


def test_demos_are_deterministic_for_a_seed(demos_file):
    again = demos_mod.collect_demos(**DEMO_KW)
    saved = demos_mod.load_demos(demos_file)
    for key in demos_mod.ARRAY_KEYS:
        np.testing.assert_array_equal(again[key], saved[key], err_msg=key)
    other = demos_mod.collect_demos(**{**DEMO_KW, "seed": 4})
    assert not np.array_equal(other["executed_actions"], again["executed_actions"])


def test_demos_without_noise_apply_the_experts_action_and_match_a_plain_rollout():
    d = demos_mod.collect_demos(episodes=1, track="double-lane-change", speeds_kph=(20.0,), seed=0, max_steps=40)
    np.testing.assert_array_equal(d["actions"], d["executed_actions"])
    env = gym.make(ENV_ID, config={"track": "double-lane-change", "speed_limit_kph": 20.0})
    obs, info = env.reset(seed=0)
    ctrl = make_controller("clothoid")
    ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params, dt=0.01)
    for t in range(40):
        np.testing.assert_array_equal(obs, d["observations"][t])
        action = ctrl.action(info["state"], obs)
        np.testing.assert_array_equal(action, d["actions"][t])
        obs, reward, *_, info = env.step(action)
        assert reward == pytest.approx(float(d["rewards"][t]), rel=1e-6)


def test_demos_driven_by_a_learner_keep_the_experts_labels_along_its_trajectory():
    """DAgger data: the driver's actions are applied, the labels are those of an expert stepped along the way."""
    def driver(obs):
        return np.array([0.05 * np.sin(obs[0] + len(obs))], np.float32)  # not the expert

    d = demos_mod.collect_demos(episodes=1, track="double-lane-change", speeds_kph=(20.0,), seed=0, max_steps=60,
                                driver=driver)
    assert d["metadata"]["driver"] == "learner"
    env = gym.make(ENV_ID, config={"track": "double-lane-change", "speed_limit_kph": 20.0})
    obs, info = env.reset(seed=0)
    ctrl = make_controller("clothoid")
    ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params, dt=0.01)
    for t in range(60):
        np.testing.assert_array_equal(obs, d["observations"][t])
        np.testing.assert_array_equal(ctrl.action(info["state"], obs), d["actions"][t])
        np.testing.assert_array_equal(driver(obs), d["executed_actions"][t])
        obs, *_, info = env.step(d["executed_actions"][t])
    assert not np.array_equal(d["actions"], d["executed_actions"])


def test_demos_write_is_atomic(tmp_path, monkeypatch):
    data = demos_mod.collect_demos(episodes=1, track="double-lane-change", speeds_kph=(20.0,), max_steps=5)
    path = tmp_path / "demos.npz"
    demos_mod.save_demos(path, data)
    before = path.read_bytes()

    def broken(fh, **arrays):
        fh.write(b"PK\x03\x04 half a file")
        raise OSError("disk full")

    monkeypatch.setattr(demos_mod.np, "savez_compressed", broken)
    with pytest.raises(OSError, match="disk full"):
        demos_mod.save_demos(path, data)
    with pytest.raises(OSError):
        demos_mod.save_demos(tmp_path / "new.npz", data)
    assert path.read_bytes() == before  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.npz"]  # no partial or temp file


def test_demos_cli(tmp_path, capsys):
    out = tmp_path / "sub" / "d.npz"
    assert train_main(["demos", "--episodes", "1", "--track", "double-lane-change", "--speeds", "20",
                       "--max-steps", "20", "--out", str(out)]) == 0
    d = demos_mod.load_demos(out)
    assert len(d["observations"]) == 20 and d["metadata"]["command"].startswith("python -m train")
    with pytest.raises(SystemExit) as exc:
        train_main(["demos", "--episodes", "0", "--out", str(tmp_path / "x.npz")])
    assert exc.value.code == 2 and "episodes must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_load_demos_errors(tmp_path):
    with pytest.raises(ValueError, match="does not exist.*python -m train demos"):
        demos_mod.load_demos(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a demos file"):
        demos_mod.load_demos(tmp_path / "other.npz")


def test_discounted_returns():
    r = np.array([1.0, 1.0, 1.0, 2.0, 2.0])
    np.testing.assert_allclose(demos_mod.discounted_returns(r, np.array([3, 2]), 0.5),
                               [1.75, 1.5, 1.0, 3.0, 2.0])


# -- BC + PPO ---------------------------------------------------------------------------------------
def test_ppo_trains_saves_and_writes_a_sidecar(tiny_models):
    path, sidecar = tiny_models[0]
    assert path.is_file() and path.stat().st_size < 2_000_000
    on_disk = json.loads(ppo_mod.sidecar_path(path).read_text())
    assert on_disk["config"]["seed"] == 0 and on_disk["command"] == "test"
    assert on_disk["training_curve"] and all("mean_step_reward" in r for r in on_disk["training_curve"])
    assert on_disk["training_curve"][-1]["timesteps"] >= 128
    assert on_disk["behaviour_cloning"]["samples"] == 300 and len(on_disk["behaviour_cloning"]["epochs"]) == 1
    (dagger,) = on_disk["dagger"]  # one round of two learner episodes of 50 steps, re-fit on 300 + 100 steps
    assert dagger["steps"] == 100 and dagger["aggregate_steps"] == 400 and len(dagger["bc_epochs"]) == 1
    assert on_disk["config"]["random_radius_m"] == [5.8, 60.0] and "dagger_s" in on_disk["times_s"]
    assert sorted(p.name for p in path.parent.iterdir()) == ["a.json", "a.zip", "b.json", "b.zip"]


def test_trained_model_drives_the_env_through_the_controller(tiny_models):
    ctrl = make_controller("ppo", model_path=str(tiny_models[0][0]))
    env = gym.make(ENV_ID, config={"track": "paper", "speed_limit_kph": 15.0})
    obs, info = env.reset(seed=0)
    ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params, dt=0.01)
    for _ in range(20):
        action = ctrl.action(info["state"], obs)
        assert action.shape == (1,) and action.dtype == np.float32 and -1 <= action[0] <= 1
        assert ctrl.last_command == pytest.approx(env.unwrapped.vehicle_params.action_to_steering_wheel(action), abs=1e-5)
        obs, reward, terminated, truncated, info = env.step(action)
        assert np.isfinite(reward) and not (terminated or truncated)


def test_the_comparison_runs_the_ppo_controller(tiny_models):
    result = runner.run_episode("ppo", "double-lane-change", 20.0, controller_kwargs={"model_path": str(tiny_models[0][0])})
    assert result.row["controller"] == "ppo" and result.row["steps"] > 0 and np.isfinite(result.row["rms_lateral_m"])


def test_same_seed_gives_the_same_policy(tiny_models):
    (a, _), (b, _) = tiny_models
    ca, cb = PPOController(str(a)), PPOController(str(b))
    env = gym.make(ENV_ID, config={"track": "double-lane-change"})
    obs, info = env.reset(seed=0)
    for ctrl in (ca, cb):
        ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params)
    for _ in range(10):
        act_a, act_b = ca.action(info["state"], obs), cb.action(info["state"], obs)
        np.testing.assert_array_equal(act_a, act_b)
        obs, *_, info = env.step(act_a)
    pa, pb = ca.model.policy.state_dict(), cb.model.policy.state_dict()
    assert all(np.array_equal(pa[k].numpy(), pb[k].numpy()) for k in pa)


# -- errors -----------------------------------------------------------------------------------------
def test_missing_model_names_the_path_and_the_command(tmp_path):
    with pytest.raises(ValueError, match=r"nope\.zip.*not found.*python -m train ppo"):
        PPOController(str(tmp_path / "nope.zip"))
    with pytest.raises(ValueError, match="python -m train ppo"):
        make_controller("ppo", model_path=str(tmp_path / "nope.zip"))


def test_bad_observations_are_refused(tiny_models):
    ctrl = PPOController(str(tiny_models[0][0]))
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params)
    with pytest.raises(ValueError, match="needs the env observation"):
        ctrl.act(info["state"], None)
    with pytest.raises(ValueError, match=r"shape \(5,\).*expects \(%d,\)" % obs.shape[0]):
        ctrl.act(info["state"], np.zeros(5, np.float32))


def test_set_keys(tmp_path, capsys):
    cfg = ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["learning_rate=3e-5", "speed_range_kph=[9, 21]",
                                                          "reward_yaw_weight=0.7", "target_kl=null"])
    assert cfg.learning_rate == 3e-5 and cfg.speed_range_kph == (9.0, 21.0) and cfg.target_kl is None
    assert cfg.env_overrides == {"reward_yaw_weight": 0.7}
    with pytest.raises(ValueError, match="unknown --set key 'bogus'.*training keys: timesteps"):
        ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["bogus=1"])
    with pytest.raises(ValueError, match="random_min_radius_m: set the training field random_radius_m"):
        ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["random_min_radius_m=6"])
    assert ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["random_radius_m=[6, 20]"]).random_radius_m == (6.0, 20.0)
    with pytest.raises(ValueError, match="random_min_radius_m"):
        ppo_mod.check_config(ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["random_radius_m=[9, 8]"]))
    with pytest.raises(ValueError, match="dagger_rounds"):
        ppo_mod.check_config(ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["dagger_rounds=-1"]))
    with pytest.raises(ValueError, match="cannot set the env's 'policy_frequency'"):
        ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["policy_frequency=50"])
    with pytest.raises(ValueError, match="n_steps=.*expected a value like"):
        ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["n_steps=1.5"])
    with pytest.raises(ValueError, match="observation has shape"):
        ppo_mod.check_config(ppo_mod.apply_overrides(ppo_mod.TrainConfig(), ["comm_delay_s=0.2"]))
    out = tmp_path / "m.zip"
    for argv, message in ((["--set", "bogus=1"], "unknown --set key"),
                          (["--demos", str(tmp_path / "none.npz")], "does not exist")):
        with pytest.raises(SystemExit) as exc:
            train_main(["ppo", "--out", str(out), *argv])
        assert exc.value.code == 2 and message in capsys.readouterr().err
    assert not out.exists()


def test_failed_training_leaves_no_model(demos_file, tmp_path, monkeypatch):
    def broken(self, *args, **kwargs):
        raise RuntimeError("interrupted")

    monkeypatch.setattr("stable_baselines3.PPO.learn", broken)
    with pytest.raises(RuntimeError, match="interrupted"):
        ppo_mod.train(_tiny_config(demos_file, tmp_path / "m.zip"), log=lambda s: None)
    assert list(tmp_path.iterdir()) == []


# -- the registry and the comparison's default list ------------------------------------------------
def test_ppo_is_ready_only_with_its_default_model(tmp_path, monkeypatch, tiny_models):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "models").mkdir()  # a model in the working directory is never picked up by default
    (tmp_path / "models" / "ppo_lane_following.zip").write_bytes(tiny_models[0][0].read_bytes())
    monkeypatch.setattr(agents.ppo, "DEFAULT_MODEL_PATH", tmp_path / "pkg" / "ppo_lane_following.zip")
    assert "ppo" in agents.base.available_controllers()
    assert "ppo" not in ready_controllers()
    assert {"clothoid", "pure-pursuit", "stanley"} <= set(ready_controllers())
    assert "ppo" not in plan.check_controllers(None)
    with pytest.raises(ValueError, match="make train"):
        plan.check_controllers(["ppo"])
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "ppo_lane_following.zip").write_bytes(tiny_models[0][0].read_bytes())
    assert "ppo" in ready_controllers()
    assert PPOController().model_path == tmp_path / "pkg" / "ppo_lane_following.zip"


def test_compare_cli_with_ppo_and_no_model_fails_before_running(tmp_path, monkeypatch, capsys):
    from eval.__main__ import main as eval_main
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(agents.ppo, "DEFAULT_MODEL_PATH", tmp_path / "pkg" / "ppo_lane_following.zip")
    with pytest.raises(SystemExit) as exc:
        eval_main(["compare", "--controllers", "ppo", "--no-figures", "--no-progress", "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "not found" in err and "make train" in err
    assert not (tmp_path / "out").exists()
