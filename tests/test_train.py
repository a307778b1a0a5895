"""train/ and agents/learned.py: Minari demos, behaviour cloning, the PPO agents (smoke runs that save,
reload and resume), weights-only model files, and the shipped models.

Training here is only a smoke run: a few thousand steps with validation episodes cut short.
"""
import json
import os
import pickle
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import agents.learned as learned
from agents import make_controller, rollout
from agents.learned import AGENTS, load_model, model_paths, shipped_seeds, to_sb3
from train import bc, common, demos, ppo

ROOT = Path(__file__).resolve().parents[1]
QUIET = dict(log=lambda *a: None)
#: a short rollout (8 envs x 16 steps) for smoke runs that need one PPO update, not many samples
SHORT_ROLLOUT = {"n_steps": 16, "batch_size": 64}


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("minari")
    episodes = demos.collect_episodes(2, seed=0, max_steps=300)
    demos.write_dataset(episodes, root)
    return root


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory, dataset_dir):
    """A models folder with a tiny bc model of seed 0 (bc-ppo starts from it)."""
    d = tmp_path_factory.mktemp("models")
    bc.train(seed=0, epochs=2, demos_dir=str(dataset_dir), out=str(d / "bc" / "seed0.pt"), validation_max_steps=50,
             **QUIET)
    return d


def test_the_minari_dataset_round_trip(dataset_dir):
    ds = demos.load_demos(dataset_dir)
    assert ds.total_episodes == 2 and ds.total_steps == 600
    ep = next(iter(ds.iterate_episodes()))
    assert ep.observations.shape == (301, 59) and ep.actions.shape == (300, 1)
    assert ep.rewards.shape == ep.terminations.shape == ep.truncations.shape == (300,)
    assert set(ep.infos) >= {"applied_action", "lateral_error", "episode_seed"}
    # recover_environment rebuilds the training env; the episode seed gives back its road and plant
    env = ds.recover_environment()
    assert env.unwrapped.config["track"] == "random" and env.unwrapped.config["randomize"]
    obs, info = env.reset(seed=int(ep.infos["episode_seed"][0]))
    np.testing.assert_array_equal(obs, ep.observations[0])
    # the labels are the expert's actions on the recorded states
    expert = make_controller("clothoid")
    from agents import reset_controller
    reset_controller(expert, env)
    np.testing.assert_allclose(expert.action(info["state"], obs), ep.actions[0], atol=1e-7)


def test_demos_are_deterministic_and_written_whole(tmp_path):
    a = demos.collect_episodes(1, seed=5, max_steps=80)
    b = demos.collect_episodes(1, seed=5, max_steps=80)
    np.testing.assert_array_equal(a[0]["observations"], b[0]["observations"])
    np.testing.assert_array_equal(a[0]["actions"], b[0]["actions"])
    dead = 999_999_999  # no such process: folders a killed write left behind
    (tmp_path / f".staging-{dead}-abc" / "x").mkdir(parents=True)
    old_copy = tmp_path / demos.DATASET_ID
    (old_copy.parent / f".old-{old_copy.name}-{dead}").mkdir(parents=True)
    demos.write_dataset(a, tmp_path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".staging")]
    assert [p.name for p in old_copy.parent.iterdir()] == [old_copy.name]
    with pytest.raises(ValueError, match="no Minari dataset.*python -m train demos"):
        demos.load_demos(tmp_path / "nothing")
    with pytest.raises(ValueError, match="episodes"):
        demos.collect_episodes(0)
    with pytest.raises(ValueError, match="noise"):
        demos.collect_episodes(1, noise=float("nan"))
    # an id that is not Minari's, or that would leave the root folder, is refused before anything is written
    victim = tmp_path / "victim-v0"
    victim.mkdir()
    for bad in ("../victim-v0", "no-version", "a/../../b-v0", "/abs/x-v0", "x-v0/"):
        with pytest.raises(ValueError, match=r"is not of the form \(namespace/\)name-v\(version\)"):
            demos.write_dataset(a, tmp_path / "root", bad)
        with pytest.raises(ValueError, match="is not of the form"):
            demos.load_demos(tmp_path / "root", bad)
    assert victim.is_dir() and not (tmp_path / "root").exists()
    assert demos.check_dataset_id("ns/sub/name_2-v12") == "ns/sub/name_2-v12"


def test_a_partial_or_corrupt_dataset_is_refused_and_left_as_it_is(dataset_dir, tmp_path):
    import shutil

    import h5py

    def copy(name):
        root = tmp_path / name
        shutil.copytree(dataset_dir, root)
        return root, root / demos.DATASET_ID / "data"

    cases = []
    root, data = copy("badmeta")
    (data / "metadata.json").write_text('{"dataset_id": ')
    cases.append(root)
    root, data = copy("nohdf5")
    (data / "main_data.hdf5").unlink()
    cases.append(root)
    root, data = copy("nodata")
    shutil.rmtree(data)
    cases.append(root)
    for root in cases:
        before = sorted((p.relative_to(root), p.stat().st_size) for p in root.rglob("*"))
        with pytest.raises(ValueError, match="is not a Minari dataset that can be read") as err:
            demos.load_demos(root)
        assert not isinstance(err.value, demos.DemosMissing)
        with pytest.raises(ValueError, match="is not a Minari dataset that can be read"):  # bc does not write over it
            bc.train(seed=0, epochs=1, demos_dir=str(root), out=str(tmp_path / "m.pt"), **QUIET)
        assert sorted((p.relative_to(root), p.stat().st_size) for p in root.rglob("*")) == before
    assert not (tmp_path / "m.pt").exists()
    # readable, but its numbers are not a demonstration's
    root, data = copy("nan")
    with h5py.File(data / "main_data.hdf5", "r+") as f:
        f["episode_0/observations"][3, 5] = np.nan
    with pytest.raises(ValueError, match="episode 0: a NaN or infinite value"):
        demos.dataset_arrays(demos.load_demos(root))
    root, data = copy("big")
    with h5py.File(data / "main_data.hdf5", "r+") as f:
        f["episode_1/actions"][7] = 5.0
    with pytest.raises(ValueError, match=r"episode 1: an action outside the action space \[-1, 1\]"):
        demos.dataset_arrays(demos.load_demos(root))
    with pytest.raises(ValueError, match=r"expected \(T \+ 1, 31\) and \(T, 1\)"):
        demos.dataset_arrays(demos.load_demos(dataset_dir), (31,))


def test_behaviour_cloning_lowers_its_loss(dataset_dir):
    ds = demos.load_demos(dataset_dir)
    data = demos.dataset_arrays(ds)
    model = bc.build_ppo(0)
    import torch
    with torch.no_grad():
        mean = model.policy.get_distribution(torch.as_tensor(data["observations"])).distribution.mean.numpy()
    before = float(np.mean((mean - data["actions"]) ** 2))
    losses = bc.fit(model.policy, data["observations"], data["actions"], epochs=80, batch_size=64)
    assert losses[-1] < 0.5 * losses[0] and losses[-1] < 0.2 * before
    with pytest.raises(ValueError, match="as many observations as actions"):
        bc.fit(model.policy, data["observations"][:3], data["actions"][:2])


def test_bc_saves_a_weights_only_model_that_loads(model_dir):
    weights, sidecar = model_dir / "bc" / "seed0.pt", model_dir / "bc" / "seed0.json"
    meta = json.loads(sidecar.read_text())
    assert meta["agent"] == "bc" and meta["observation_shape"] == [59] and meta["bc_losses"]
    assert meta["sha256"] == learned.sha256_file(weights) and "versions" in meta and "times" in meta
    assert meta["machine"]["cpu"] and meta["machine"]["simd"] and meta["machine"]["cores"] >= 1
    ctrl = make_controller("bc", model_path=str(weights))
    env = common.make_env({"track": "double-lane-change"})
    ep = rollout(env, ctrl, seed=0, max_steps=50)
    assert ep.steps == 50


@pytest.mark.parametrize("agent", ["ppo", "bc-ppo", "residual-ppo"])
def test_ppo_agents_train_save_reload_and_resume(agent, model_dir, tmp_path, monkeypatch):
    monkeypatch.setattr(learned, "MODEL_DIR", model_dir)  # bc-ppo starts from the fixture's bc model
    out, ckpt = tmp_path / f"{agent}.pt", tmp_path / "ckpt"
    kw = dict(eval_freq=512, critic_warmup=512, validation_max_steps=50, progress=False,
              hyperparams={"n_steps": 64, "batch_size": 64}, **QUIET)
    side = ppo.train(agent, 0, timesteps=1024, out=str(out), checkpoint_dir=str(ckpt),
                     tensorboard_log=str(tmp_path / "tb"), **kw)
    assert side["agent"] == agent and side["trained_timesteps"] >= 1024
    assert [r["timesteps"] for r in side["curve"]][0] == 0 and len(side["curve"]) >= 2
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))
    ctrl = make_controller(agent, model_path=str(out))
    env = common.make_env({"track": "double-lane-change"})
    a = rollout(env, ctrl, seed=0, max_steps=30).final_observation
    b = rollout(env, ctrl, seed=0, max_steps=30).final_observation
    np.testing.assert_array_equal(a, b)  # deterministic
    resumed = ppo.train(agent, 0, timesteps=1536, out=str(tmp_path / "resumed.pt"),
                        resume=str(ckpt / f"{agent}_seed0_last.pt"), **kw)
    assert resumed["trained_timesteps"] >= 1536
    assert [r["timesteps"] for r in resumed["curve"]][:len(side["curve"]) - 1] == \
        [r["timesteps"] for r in side["curve"]][:-1]
    import torch
    if agent == "residual-ppo":  # a checkpoint whose expert ratio counts other roads is refused before training
        payload = torch.load(ckpt / f"{agent}_seed0_last.pt", weights_only=True)
        best = json.loads(payload["best_json"])
        payload["best_json"] = json.dumps({**best, "expert_roads": best["expert_roads"][:-1]})
        torch.save(payload, tmp_path / "old.pt")
        with pytest.raises(ValueError, match=f"on {common.EXPERT_RATIO_ROADS - 1} roads.*"
                                             f"on {common.EXPERT_RATIO_ROADS}"):
            ppo.train(agent, 0, timesteps=2048, out=str(tmp_path / "old-resumed.pt"), resume=str(tmp_path / "old.pt"), **kw)
    # each agent's rule: ppo keeps by the near-limit turns, residual-ppo by its worst road, bc-ppo by the RMS
    rule = {"ppo": "turn_ratio", "bc-ppo": "rms", "residual-ppo": "expert_ratio"}[agent]
    assert side["settings"].get("selection", "rms") == rule and (rule in side["kept"]) == (rule != "rms")
    payload = torch.load(ckpt / f"{agent}_seed0_last.pt", weights_only=True)
    best = json.loads(payload["best_json"])
    assert best.pop("selection") == rule
    if agent == "ppo":  # ppo's runs before the rule was stored were kept by the RMS, with no expert reference
        del best["expert_roads"]
    payload["best_json"] = json.dumps(best)
    torch.save(payload, tmp_path / "unstored.pt")
    if agent == "ppo":  # so such a checkpoint is refused: its kept model was chosen by another rule
        with pytest.raises(ValueError, match="kept checkpoints by 'rms', this one by 'turn_ratio'"):
            ppo.train(agent, 0, timesteps=1536, out=str(tmp_path / "again.pt"), resume=str(tmp_path / "unstored.pt"), **kw)
        return
    # a checkpoint written before the rule was stored is read as its agent's rule, and resumes
    again = ppo.train(agent, 0, timesteps=1536, out=str(tmp_path / "again.pt"), resume=str(tmp_path / "unstored.pt"), **kw)
    assert [r["rms_lateral_m"] for r in again["curve"]] == [r["rms_lateral_m"] for r in resumed["curve"]]


def test_each_agent_trains_in_its_own_env_and_the_sidecar_records_it():
    yaml_env = common.train_env_config()
    ppo_env = ppo.agent_env_config(ppo.AGENTS["ppo"])
    assert ppo_env["policy_frequency"] == 20 and yaml_env.get("policy_frequency", 100) == 100
    assert ppo_env["randomize"]["initial_lateral_offset_m"] == (-1.0, 1.0)
    for key, rng in yaml_env["randomize"].items():  # the YAML's plant ranges are kept
        assert tuple(ppo_env["randomize"][key]) == tuple(rng)
    # ppo draws arcs of 5.8-20 m, as residual-ppo does; bc-ppo keeps the YAML's roads, those of its clone
    assert ppo_env["random_max_radius_m"] == 20.0 and yaml_env["random_max_radius_m"] == 60.0
    assert ppo.agent_env_config(ppo.AGENTS["bc-ppo"]) == {**ppo_env, "random_max_radius_m": 60.0}
    residual_env = ppo.agent_env_config(ppo.AGENTS["residual-ppo"])  # the same, at 100 Hz on roads of tighter arcs
    assert residual_env == {**ppo_env, "policy_frequency": 100, "random_max_radius_m": 20.0}
    assert ppo.AGENTS["residual-ppo"]["residual_period_s"] == 0.05  # its correction is decided at 20 Hz
    assert residual_env["random_min_radius_m"] == yaml_env["random_min_radius_m"]
    assert ppo.agent_env_config({}) == yaml_env  # what demos and bc use
    assert ppo.agent_env_config(ppo.AGENTS["ppo"], {"policy_frequency": 50})["policy_frequency"] == 50
    meta = json.loads(learned.model_paths("ppo", 0)[1].read_text())
    assert meta["train_env"]["policy_frequency"] == 20  # the shipped ppo models were trained so
    assert meta["train_env"]["random_max_radius_m"] == 20.0
    assert meta["settings"]["selection"] == "turn_ratio" and meta["kept"]["turn_ratio"] > 0  # and kept so


def test_training_reward_pays_a_relative_cut_alike_at_millimetres_and_decimetres():
    """Cutting the lateral error by 10 % earns every PPO agent's training reward (the env's, e0 = 1 mm)
    about as much at 2 mm (a gentle road's error) as at 20 cm (a tight turn's at a long delay); with
    the e0 of 3 cm of before the millimetres earned a few hundred times less, and the tight turns set
    what the agents learned."""
    def gain(config, e):
        terms = []
        for offset in (e, 0.9 * e):
            env = common.make_env({**config, "track": "straight", "randomize": None, "initial_lateral_offset_m": offset})
            env.reset(seed=0)
            terms.append(env.step(np.zeros(1, np.float32))[4]["reward_terms"]["lateral"])
        return terms[0] - terms[1]

    for agent in ppo.AGENTS:
        config = ppo.agent_env_config(ppo.AGENTS[agent])
        assert 0.5 < gain(config, 0.002) / gain(config, 0.2) < 2.0, agent
    before = {**ppo.agent_env_config(ppo.AGENTS["ppo"]), "reward_lateral_scale_m": 0.03}
    assert gain(before, 0.002) / gain(before, 0.2) < 0.01


def test_residual_ppo_starts_as_the_expert(tmp_path):
    side = ppo.train("residual-ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False,
                     out=str(tmp_path / "r.pt"), critic_warmup=10_000, hyperparams=SHORT_ROLLOUT, **QUIET)
    assert side["residual_scale"] == pytest.approx(ppo.AGENTS["residual-ppo"]["residual_scale"])
    env = common.make_env({"track": "paper", "speed_limit_kph": 15})
    got, want = [], []
    rollout(env, make_controller("residual-ppo", model_path=str(tmp_path / "r.pt")), seed=0, max_steps=300,
            on_step=lambda s: got.append(s.action))
    rollout(env, make_controller("clothoid"), seed=0, max_steps=300, on_step=lambda s: want.append(s.action))
    np.testing.assert_array_equal(np.concatenate(got), np.concatenate(want))
    # its step-0 validation is the expert's, road by road (the reference of the expert ratio)
    assert side["settings"]["selection"] == "expert_ratio"
    assert len(side["expert_roads"]) == common.EXPERT_RATIO_ROADS
    assert side["curve"][0]["roads"] == side["expert_roads"]
    assert "residual_gate" not in side  # the constant bound, as the shipped models have
    # a bad gate in the sidecar is refused on load, naming the file and the key
    for bad in (0.0, "0.02", True):
        (tmp_path / "g.pt").write_bytes((tmp_path / "r.pt").read_bytes())
        (tmp_path / "g.json").write_text(json.dumps({**side, "residual_gate": bad}))
        with pytest.raises(ValueError, match=r"g\.json'?: residual_gate must be a number"):
            make_controller("residual-ppo", model_path=str(tmp_path / "g.pt"))


def test_a_mirror_odd_residual_steers_a_mirrored_road_with_the_opposite_correction(tmp_path):
    """``residual_mirror=1``: the correction is odd under the road's left-right mirror, in the SB3 policy
    that trains it and in the NumPy actor that drives it, with the same numbers; it starts as the expert."""
    import torch

    hp = {**SHORT_ROLLOUT, "residual_mirror": 1}
    side = ppo.train("residual-ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False,
                     out=str(tmp_path / "m.pt"), critic_warmup=10_000, hyperparams=hp, **QUIET)
    mirror = np.array(side["observation_mirror"], dtype=float)
    env = common.make_env({"track": "paper"})
    np.testing.assert_array_equal(mirror, np.append(env.unwrapped.observation_mirror(), -1.0))  # + the expert action
    got, want = [], []
    rollout(env, make_controller("residual-ppo", model_path=str(tmp_path / "m.pt")), seed=0, max_steps=100,
            on_step=lambda s: got.append(s.action))
    rollout(env, make_controller("clothoid"), seed=0, max_steps=100, on_step=lambda s: want.append(s.action))
    np.testing.assert_array_equal(np.concatenate(got), np.concatenate(want))

    settings = ppo.apply_hyperparams("residual-ppo", ppo.AGENTS["residual-ppo"], hp)
    model = ppo.build_model("residual-ppo", 0, settings)
    assert not model.policy.action_net.bias.requires_grad
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():  # weights far from the zero start, so that oddness is not trivially true
        for name, p in model.policy.named_parameters():
            if name != "action_net.bias":
                p.add_(0.3 * torch.randn(p.shape, generator=gen))
    obs = np.random.default_rng(0).normal(size=(16, mirror.size)).astype(np.float32)
    with torch.no_grad():
        mean = model.policy.get_distribution(torch.as_tensor(obs)).distribution.mean.numpy()[:, 0]
        mirrored = model.policy.get_distribution(torch.as_tensor(obs * mirror)).distribution.mean.numpy()[:, 0]
    np.testing.assert_allclose(mirrored, -mean, atol=1e-6)
    assert np.abs(mean).max() > 0.1
    ctrl = learned.ResidualPPOController.from_policy(model.policy, side)
    np.testing.assert_allclose([ctrl.actor(o)[0] for o in obs], mean, atol=1e-5)  # trains as it drives
    plain = learned.MLPActor({k: v.numpy().astype(float) for k, v in model.policy.state_dict().items()})
    assert np.abs([plain(o * mirror)[0] + plain(o)[0] for o in obs]).max() > 0.1  # the plain MLP is not odd
    model.get_env().close()

    with pytest.raises(ValueError, match="observation_mirror must be a list of 60 entries"):
        learned.ResidualPPOController.from_policy(model.policy, {**side, "observation_mirror": [1, -1]})
    with pytest.raises(ValueError, match="mirror-odd"):
        to_sb3(tmp_path / "m.pt")
    with pytest.raises(ValueError, match="residual_mirror must be an integer in"):
        ppo.apply_hyperparams("residual-ppo", ppo.AGENTS["residual-ppo"], {"residual_mirror": 2})


def test_expert_ratio_is_the_worst_road_on_rms_or_max():
    def road(rms, peak, done=True):
        return {"rms_lateral_m": rms, "max_lateral_m": peak, "completed": done}
    expert = [road(0.01, 0.05), road(0.002, 0.02)]
    assert common.expert_ratio(expert, expert) == 1.0
    assert common.expert_ratio([road(0.005, 0.04), road(0.0018, 0.019)], expert) == pytest.approx(0.95)
    assert common.expert_ratio([road(0.005, 0.04), road(0.0024, 0.01)], expert) == pytest.approx(1.2)  # a gentle road lost
    assert common.expert_ratio([road(0.005, 0.06), road(0.001, 0.01)], expert) == pytest.approx(1.2)  # a peak lost
    assert common.expert_ratio([road(0.001, 0.001), road(0.001, 0.001, done=False)], expert) == float("inf")
    with pytest.raises(ValueError, match="1 roads against the expert's 2"):
        common.expert_ratio(expert[:1], expert)


def test_turn_ratio_is_the_geometric_mean_of_each_roads_worse_ratio():
    def road(rms, peak, done=True):
        return {"rms_lateral_m": rms, "max_lateral_m": peak, "completed": done}
    expert = [road(0.01, 0.05), road(0.02, 0.1)]
    assert common.turn_ratio(expert, expert) == pytest.approx(1.0)
    # road 1: the worse of 0.5 and 2.0; road 2: of 0.5 and 0.5 -> sqrt(2 * 0.5)
    assert common.turn_ratio([road(0.005, 0.1), road(0.01, 0.05)], expert) == pytest.approx(1.0)
    assert common.turn_ratio([road(0.005, 0.02), road(0.01, 0.05)], expert) == pytest.approx(0.5)
    # roads past the expert's (the 0.2 s check) take no ratio but must be completed
    check = road(1.0, 3.0)
    checks = [check] * len(common.VALIDATION_SEEDS)
    assert common.turn_ratio([road(0.005, 0.02), road(0.01, 0.05), *checks], expert) == pytest.approx(0.5)
    assert common.turn_ratio([road(0.005, 0.02), road(0.01, 0.05), *checks[1:], road(0, 0, done=False)],
                             expert) == float("inf")
    assert common.turn_ratio([road(0.005, 0.02), road(0.01, 0.05, done=False)], expert) == float("inf")
    assert common.turn_ratio([road(0, 0), road(0.01, 0.05)], [road(0, 0), expert[1]]) == pytest.approx(0.5 ** 0.5)
    # a loss where the expert has no error, or a NaN figure, is never kept (even beside a perfect road)
    assert common.turn_ratio([road(0.001, 0.001), road(0, 0)], [road(0, 0), expert[1]]) == float("inf")
    assert common.turn_ratio([road(float("nan"), 0.01), road(0.01, 0.05)], expert) == float("inf")
    with pytest.raises(ValueError, match="1 roads against the expert's 2"):
        common.turn_ratio(expert[:1], expert)
    with pytest.raises(ValueError, match="3 roads against the expert's 2: expected 2 or.* 6"):
        common.turn_ratio(expert + [check], expert)
    with pytest.raises(ValueError, match="on no road"):
        common.turn_ratio(expert, [])


def test_the_turn_roads_are_the_validation_roads_then_tighter_ones_then_the_delay_check():
    ctrl = make_controller("stanley")
    with_check = common.validate_turns(ctrl, max_steps=30, workers=2)
    assert len(with_check) == common.TURN_RATIO_ROADS + len(common.VALIDATION_SEEDS)
    assert common.validate_turns(ctrl, max_steps=30, check=False) == with_check[:common.TURN_RATIO_ROADS]
    n = len(common.VALIDATION_SEEDS)
    assert common.pool(with_check[:n]) == common.validate(ctrl, max_steps=30)
    for i, speed in enumerate(common.TURN_SPEEDS_KPH):
        turns = common.validate(ctrl, common.TURN_CONFIG, speeds_kph=(speed,) * n, max_steps=30)
        assert common.pool(with_check[(1 + i) * n:(2 + i) * n]) == turns
    assert common.pool(with_check[3 * n:]) == common.validate_tight(ctrl, max_steps=30)


def test_selection_by_turn_ratio_keeps_the_checkpoint_that_takes_the_turns_best(tmp_path, monkeypatch):
    """``--selection turn_ratio``: not the lowest pooled RMS on the validation roads, and never a checkpoint
    that leaves a road of the 0.2 s check. Resuming its run by another rule is refused."""
    n, k = len(common.VALIDATION_SEEDS), common.TURN_RATIO_ROADS

    def roads(val_rms, turn_rms, check_done=True, check=True):
        out = [{"rms_lateral_m": val_rms if i < n else turn_rms, "max_lateral_m": 5 * (val_rms if i < n else turn_rms),
                "completed": True, "sq": 100 * val_rms ** 2, "steps": 100, "reward": 90.0} for i in range(k)]
        return out + ([{**out[-1], "completed": check_done}] * n if check else [])

    # the expert (no check roads), step 0, A (the lowest RMS, worse in the turns), B, C (best turns, leaves a check road)
    script = [roads(0.01, 0.02, check=False), roads(0.5, 0.5, check_done=False), roads(0.001, 0.04),
              roads(0.002, 0.02), roads(0.002, 0.01, check_done=False)]
    calls = []

    def validate_turns(ctrl, max_steps=None, workers=1, check=True):
        calls.append(check)
        assert check == (len(calls) > 1)  # the expert's reference drives no check roads
        return script[len(calls) - 1] if len(calls) <= len(script) else roads(0.5, 0.5, check_done=False)

    monkeypatch.setattr(common, "validate_turns", validate_turns)
    side = ppo.train("ppo", 0, timesteps=512, eval_freq=128, progress=False, out=str(tmp_path / "p.pt"),
                     hyperparams=SHORT_ROLLOUT, selection="turn_ratio", checkpoint_dir=str(tmp_path / "ck"), **QUIET)
    assert side["settings"]["selection"] == "turn_ratio"
    ratios = [row["turn_ratio"] for row in side["curve"]]
    a = (0.1 ** n * 2 ** (k - n)) ** (1 / k)
    b = (0.2 ** n * 1.0 ** (k - n)) ** (1 / k)
    assert ratios[:4] == [float("inf"), pytest.approx(a), pytest.approx(b), float("inf")]
    assert side["curve"][1]["rms_lateral_m"] < side["curve"][2]["rms_lateral_m"]  # the pooled RMS prefers A
    assert side["kept"] == {"timesteps": side["curve"][2]["timesteps"], "rms_lateral_m": pytest.approx(0.002),
                            "turn_ratio": pytest.approx(b)}
    assert len(side["expert_roads"]) == k and len(side["curve"][2]["roads"]) == k + n
    ckpt = str(tmp_path / "ck" / "ppo_seed0_last.pt")
    for other in ("rms", "expert_ratio"):
        with pytest.raises(ValueError, match="kept checkpoints by 'turn_ratio'"):
            ppo.train("ppo", 0, timesteps=640, eval_freq=128, progress=False, out=str(tmp_path / "q.pt"),
                      hyperparams=SHORT_ROLLOUT, selection=other, resume=ckpt, **QUIET)
    with pytest.raises(ValueError, match="unknown selection 'best'; one of rms, expert_ratio, turn_ratio"):
        ppo.train("ppo", 0, timesteps=1, selection="best", **QUIET)


def test_the_circuit_like_validation_road_is_where_the_expert_errs_below_a_millimetre():
    """The road that catches a correction adding error near the expert's floor (train.common):
    the expert completes it with an RMS lateral error under 1 mm, as on the circuits at 10 km/h."""
    (config, seed, speed), = zip([common.CIRCUIT_LIKE_CONFIG], common.CIRCUIT_LIKE_SEEDS, common.CIRCUIT_LIKE_SPEEDS_KPH)
    road = common._drive_road(make_controller("clothoid"), config, seed, speed, None)
    assert road["completed"] and 1e-4 < road["rms_lateral_m"] < 1e-3


def test_the_straight_and_arc_validation_roads_have_no_bends_and_the_expert_errs_below_a_millimetre():
    """The roads that catch a correction steering where the expert needs nothing (train.common): only
    straights and arcs of at least 150 m radius, where the expert's RMS lateral error is under 1 mm."""
    import gymnasium as gym
    import envs

    for seed, speed in zip(common.STRAIGHT_ARC_SEEDS[:1], common.STRAIGHT_ARC_SPEEDS_KPH):
        env = gym.make(envs.ENV_ID, config={"track": "random", **common.STRAIGHT_ARC_CONFIG})
        env.reset(seed=seed)
        curvature = np.abs(env.unwrapped.path.curvature)
        assert curvature.max() < 1.0 / 140.0  # no S-bend (R 15-60 m) or lane change
        road = common._drive_road(make_controller("clothoid"), common.STRAIGHT_ARC_CONFIG, seed, speed, None)
        assert road["completed"] and 1e-5 < road["rms_lateral_m"] < 1e-3


def test_validation_roads_driven_in_parallel_give_the_same_figures():
    ctrl = make_controller("residual-ppo", model_path=str(model_paths("residual-ppo", 0)[0]))
    serial = common.validate_roads(ctrl, max_steps=40, workers=1)
    assert common.validate_roads(ctrl, max_steps=40, workers=2) == serial
    assert [r["steps"] for r in serial] == [40] * common.EXPERT_RATIO_ROADS
    assert common.validate(ctrl, max_steps=40, workers=2) == common.pool(serial[:len(common.VALIDATION_SEEDS)])


def test_residual_keeps_the_checkpoint_that_beats_the_expert_on_every_road(tmp_path, monkeypatch):
    """Not the lowest pooled RMS: a checkpoint far better on the tight roads but worse on one gentle
    road is passed over for one a little better everywhere."""
    n = common.EXPERT_RATIO_ROADS

    def roads(rms, gentle_rms=None, done=True):
        out = []
        for i in range(n):
            r = gentle_rms if (gentle_rms is not None and i == n - 1) else rms
            out.append({"rms_lateral_m": r, "max_lateral_m": 5 * r, "completed": done, "sq": r * r * 100,
                        "steps": 100, "reward": 90.0})
        return out

    script = [roads(0.01), roads(0.01), roads(0.005, gentle_rms=0.012), roads(0.009)]  # expert, step 0, A, B
    calls = []
    monkeypatch.setattr(common, "validate_roads",
                        lambda ctrl, max_steps=None, workers=1: calls.append(1) or (script[len(calls) - 1] if len(calls) <= 4
                                                                         else roads(0.001, done=False)))
    side = ppo.train("residual-ppo", 0, timesteps=384, eval_freq=128, progress=False, out=str(tmp_path / "r.pt"),
                     critic_warmup=0, hyperparams=SHORT_ROLLOUT, **QUIET)
    ratios = [row["expert_ratio"] for row in side["curve"]]
    assert ratios[:3] == [1.0, pytest.approx(1.2), pytest.approx(0.9)] and ratios[3] == float("inf")
    assert side["curve"][1]["rms_lateral_m"] < side["curve"][2]["rms_lateral_m"]  # the pooled RMS prefers A
    assert side["kept"] == {"timesteps": side["curve"][2]["timesteps"], "rms_lateral_m": pytest.approx(0.009),
                            "expert_ratio": pytest.approx(0.9)}


def test_residual_hold_cycles():
    assert learned.hold_cycles(None, 0.01) == 1 and learned.hold_cycles(0.05, 0.01) == 5
    assert learned.hold_cycles(0.05, 0.05) == 1 and learned.hold_cycles(0.05, 0.1) == 1  # at least every cycle
    assert learned.hold_cycles(0.05, 1 / 30) == 2  # the nearest whole number of cycles
    for period, dt, says in ((0.0, 0.01, "residual_period_s"), (float("nan"), 0.01, "residual_period_s"),
                             (2.0, 0.01, "residual_period_s"), (0.05, 0.0, "dt"), (0.05, float("inf"), "dt")):
        with pytest.raises(ValueError, match=says):
            learned.hold_cycles(period, dt)


def test_residual_gate_opens_with_the_curvature_change_ahead():
    """Closed on a straight or a steady arc, linear in the largest curvature change between the projection
    and the previews, fully open at ``gate``; None is the constant bound of the models before it."""
    from envs.lane_following import curvature_indices

    n = common.make_env({"track": "paper"}).observation_space.shape[0]
    idx = curvature_indices(n)
    obs = np.zeros(n)
    assert learned.residual_gate(obs, idx, 0.1) == 0.0 and learned.residual_gate(obs, idx, None) == 1.0
    obs[idx] = 0.4  # a steady arc: every curvature entry the same
    assert learned.residual_gate(obs, idx, 0.1) == 0.0
    obs[idx[-1]] = 0.43  # the arc tightens 20 m ahead
    assert learned.residual_gate(obs, idx, 0.1) == pytest.approx(0.3)
    obs[idx[-1]] = 0.2  # and opens fully once the change reaches the gate, in either direction
    assert learned.residual_gate(obs, idx, 0.1) == 1.0
    for bad in (0.0, -0.1, float("nan"), 5.0, True, "0.1"):
        with pytest.raises(ValueError, match="residual_gate"):
            learned.check_residual_gate(bad)
    with pytest.raises(ValueError, match="residual_gate must be"):
        ppo.apply_hyperparams("residual-ppo", ppo.AGENTS["residual-ppo"], {"residual_gate": 0.0})
    with pytest.raises(ValueError, match="not this env's"):
        curvature_indices(n + 1)
    for offsets in ((5.0,), (1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0), tuple(range(1, 33))):
        names = common.make_env({"track": "paper", "preview_offsets_m": offsets}).unwrapped.observation_layout()
        assert [names[i] for i in curvature_indices(len(names))] == \
            ["curvature", "curvature_after_delay"] + [f"preview_{d:g}m_curvature" for d in offsets]


@pytest.mark.parametrize("period_s, cycles, gate", [(0.05, 5, None), (None, 1, None), (0.05, 5, 0.05)])
def test_residual_training_env_and_controller_apply_the_same_held_correction(period_s, cycles, gate):
    """The training wrapper and the evaluation controller drive the env with identical commands: the
    expert every 100 Hz cycle plus a correction decided every ``period_s`` and held in between (with a
    ``gate``, its bound opened each cycle by the curvature change ahead)."""
    import gymnasium as gym
    import torch

    settings = {**ppo.AGENTS["residual-ppo"], "residual_period_s": period_s}
    model = ppo.build_model("residual-ppo", 0, settings)
    with torch.no_grad():  # a policy that corrects: the first policy of training would be the expert
        torch.manual_seed(0)
        model.policy.action_net.weight.normal_(0.0, 1.0)
        model.policy.action_net.bias.fill_(0.3)
    n = model.observation_space.shape[0]
    meta = common.policy_meta("residual-ppo", model, (n - 1,), residual_scale=0.05, residual_period_s=period_s,
                              **({} if gate is None else {"residual_gate": gate}))
    ctrl = learned.ResidualPPOController.from_policy(model.policy, meta)
    # with a gate, far enough along `paper` at 20 km/h for its first bend to come into the preview (step 360)
    config, steps = ({"track": "paper", "speed_limit_kph": 15}, 60) if gate is None else \
        ({"track": "paper", "speed_limit_kph": 20}, 420)
    want, gates = [], []

    def record(s):
        want.append(float(s.action[0]))
        gates.append(learned.residual_gate(s.observation, ctrl._curvature_idx, gate) if gate else 1.0)

    rollout(common.make_env(config), ctrl, seed=0, max_steps=steps, on_step=record)

    class Record(gym.Wrapper):
        def step(self, action):
            got.append(float(np.asarray(action).reshape(-1)[0]))
            return self.env.step(action)

    got, decisions, rewards = [], [], []
    env = ppo.make_residual_env(Record(common.make_env(config)), 0.05, period_s, residual_gate=gate)
    obs, _ = env.reset(seed=0)
    while len(got) < steps:
        decisions.append(len(got))
        obs, reward, *_ = env.step(np.array([ctrl.policy_action(obs)], dtype=np.float32))
        rewards.append(reward)
    np.testing.assert_array_equal(np.array(got[:steps]), np.array(want, dtype=np.float32))
    assert decisions == list(range(0, steps, cycles))  # one decision per period
    if gate is not None:  # closed on the straight: exactly the expert's commands; open at the bend: corrected
        plain = []
        rollout(common.make_env(config), make_controller("clothoid"), seed=0, max_steps=steps,
                on_step=lambda s: plain.append(float(s.action[0])))
        opens = gates.index(1.0)
        assert 0 < opens and max(gates[:opens]) == 0.0
        np.testing.assert_array_equal(np.array(want[:opens]), np.array(plain[:opens]))
        assert np.abs(np.array(want[opens:]) - np.array(plain[opens:])).max() > 1e-3
    assert len(set(np.round(np.diff(want), 6))) > 2 and all(0.0 <= r <= 1.0 for r in rewards)
    # residual_penalty charges the squared correction, and changes nothing else
    charged = ppo.make_residual_env(common.make_env(config), 0.05, period_s, residual_penalty=0.5, residual_gate=gate)
    obs, _ = charged.reset(seed=0)
    for reward in rewards[:5]:
        p = ctrl.policy_action(obs)
        obs, r, *_ = charged.step(np.array([p], dtype=np.float32))
        assert r == pytest.approx(reward - 0.5 * p * p, abs=1e-7) and p != 0.0


def test_subproc_training_gives_the_same_model(tmp_path):
    kw = dict(timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False, hyperparams=SHORT_ROLLOUT,
              **QUIET)
    ppo.train("ppo", 0, out=str(tmp_path / "d.pt"), **kw)
    side = ppo.train("ppo", 0, out=str(tmp_path / "s.pt"), subproc=True, **kw)
    assert side["settings"]["subproc"] is True and side["trained_timesteps"] > 1  # one rollout and update
    a, b = load_model(tmp_path / "d.pt")[0], load_model(tmp_path / "s.pt")[0]
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_tight_turn_check_is_logged_beside_the_validation_and_leaves_the_choice_alone(tmp_path):
    kw = dict(timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False, critic_warmup=10_000,
              hyperparams={**SHORT_ROLLOUT, "tight_turn_required": 0}, **QUIET)
    side = ppo.train("residual-ppo", 0, out=str(tmp_path / "t.pt"), tight_turn_check=True, **kw)
    plain = ppo.train("residual-ppo", 0, out=str(tmp_path / "p.pt"), **kw)
    for row in side["curve"]:
        assert 0.0 <= row["tight_completed"] <= 1.0 and row["tight_rms_lateral_m"] >= 0.0
        assert row["tight_max_lateral_m"] >= row["tight_rms_lateral_m"]
    assert side["settings"]["tight_turn_check"] is True and "tight_turn_check" not in plain["settings"]
    assert not any(k.startswith("tight_") for row in plain["curve"] for k in row)
    assert side["kept"] == plain["kept"]  # the check does not choose the model
    # the same roads as the validation's, with the tight-turn plant
    ctrl = make_controller("clothoid")
    want = common.validate(ctrl, common.TIGHT_TURN_CONFIG, speeds_kph=(20.0,) * 4, max_steps=20)
    assert common.validate_tight(ctrl, max_steps=20) == want
    assert side["curve"][0]["tight_rms_lateral_m"] == want["rms_lateral_m"]  # the step-0 policy is the expert


def test_tight_turns_left_counts_the_roads_the_expert_completes_and_the_policy_leaves():
    on, off = {"completed": True}, {"completed": False}
    assert common.tight_turns_left([on, off, off, on], [on, on, off, off]) == 1  # the expert's own loss is no loss
    assert common.tight_turns_left([on, on], [on, on]) == 0
    with pytest.raises(ValueError, match="3 tight-turn roads against the expert's 2"):
        common.tight_turns_left([on] * 3, [on] * 2)
    # the validation seeds come first, then seeds no other road and no training env draws
    seeds = common.TIGHT_TURN_SEEDS
    assert seeds[:len(common.VALIDATION_SEEDS)] == common.VALIDATION_SEEDS and len(set(seeds)) == len(seeds) == 12
    others = {*common.GENTLE_SEEDS, *common.CIRCUIT_LIKE_SEEDS, *common.STRAIGHT_ARC_SEEDS}
    assert not others & set(seeds) and min(seeds) >= 1_000_000
    corners = common.CORNERS_SEEDS  # then the right-angle turns, on seeds of their own
    assert len(set(corners)) == 8 and not (others | set(seeds)) & set(corners) and min(corners) >= 1_000_000
    assert common.TIGHT_TURN_ROADS == 20 and common.CORNERS_CONFIG["track"] == "corners"


def test_a_checkpoint_that_leaves_a_tight_turn_road_is_not_kept(tmp_path, monkeypatch):
    """tight_turn_required (residual-ppo's default): the expert's 0.2 s tight-turn roads are driven once
    per run, a policy's for each checkpoint the rule would keep, and one that leaves a road the expert
    completes is refused, so the checkpoint before it stays kept."""
    assert ppo.AGENTS["residual-ppo"]["tight_turn_required"] == 1
    assert "tight_turn_required" not in ppo.AGENTS["ppo"]  # its turn ratio has its own 0.2 s rule (4 roads)
    # smoke episodes are cut short, and a cut episode is not completed: here the validation's count as
    # completed, each with a lower RMS than the one before (so every checkpoint is a candidate), and the
    # tight-turn roads are completed by the expert and left, 2 of them, by the policies of `leaves`
    real_validate, real_roads = common.validate, common.validate_tight_roads
    rms = iter(np.linspace(1.0, 0.1, 50))
    monkeypatch.setattr(common, "validate", lambda *a, **k: {**real_validate(*a, **k), "completed": 1.0,
                                                             "rms_lateral_m": float(next(rms))})
    calls, leaves = [], []

    def roads(controller, max_steps=None, workers=1):
        got = real_roads(controller, max_steps=max_steps, workers=workers)
        assert len(got) == common.TIGHT_TURN_ROADS
        if not isinstance(controller, learned.LearnedController):
            return [{**r, "completed": True} for r in got]  # the expert's, once per run
        left = leaves[len(calls)]
        calls.append(left)
        return [{**r, "completed": i >= left} for i, r in enumerate(got)]

    monkeypatch.setattr(common, "validate_tight_roads", roads)
    kw = dict(timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False, selection="rms",
              hyperparams={**SHORT_ROLLOUT, "tight_turn_required": 1})
    runs = {}
    for name, pattern in (("none left", [0, 0]), ("the last left", [0, 2]), ("all left", [2, 2])):
        leaves[:], calls[:], lines = pattern, [], []
        runs[name] = side = ppo.train("ppo", 0, out=str(tmp_path / f"{len(runs)}.pt"), log=lines.append, **kw)
        assert [row["tight_left"] for row in side["curve"]] == pattern == calls  # step 0, then the last policy
        assert side["expert_tight"] == [{"completed": True}] * 20
        refused = [line for line in lines if "refused: it left 2 of the 20 tight-turn roads" in line]
        assert len(refused) == pattern.count(2)
        final = [line for line in lines if f"{side['trained_timesteps']:>9d} steps  validation" in line]
        assert final and final[-1].endswith("(best)") == (pattern[-1] == 0)
    assert runs["none left"]["kept"]["timesteps"] == runs["none left"]["trained_timesteps"]  # the lowest RMS
    assert runs["the last left"]["kept"]["timesteps"] == 0  # the checkpoint before the refused one
    assert runs["all left"]["kept"]["timesteps"] is None  # no checkpoint passes
    plain = ppo.train("ppo", 0, out=str(tmp_path / "plain.pt"), **{**kw, "hyperparams": SHORT_ROLLOUT}, **QUIET)
    assert not any("tight_left" in row for row in plain["curve"]) and "expert_tight" not in plain
    # residual-ppo's default, by its own rule: its step-0 policy (the expert) is a candidate and stays on
    real_expert_roads = common.validate_roads
    monkeypatch.setattr(common, "validate_roads",
                        lambda *a, **k: [{**r, "completed": True} for r in real_expert_roads(*a, **k)])
    leaves[:], calls[:] = [0, 0], []
    side = ppo.train("residual-ppo", 0, out=str(tmp_path / "r.pt"), **{**kw, "selection": None,
                     "hyperparams": SHORT_ROLLOUT, "critic_warmup": 10_000}, **QUIET)
    assert side["settings"]["tight_turn_required"] == 1 and side["curve"][0]["expert_ratio"] == 1.0
    assert side["curve"][0]["tight_left"] == 0 and side["kept"]["timesteps"] is not None
    # a run of one rule is not resumed under the other, nor one whose requirement took other roads
    ckpt = tmp_path / "ck"
    ppo.train("ppo", 0, out=str(tmp_path / "c.pt"), checkpoint_dir=str(ckpt), **{**kw, "hyperparams": SHORT_ROLLOUT},
              **QUIET)
    with pytest.raises(ValueError, match="tight_turn_required was 0, this one's 1"):
        ppo.train("ppo", 0, out=str(tmp_path / "c2.pt"), resume=str(ckpt / "ppo_seed0_last.pt"), **kw, **QUIET)
    leaves[:], calls[:] = [0, 0], []
    ppo.train("ppo", 0, out=str(tmp_path / "d.pt"), checkpoint_dir=str(tmp_path / "ck2"), **kw, **QUIET)
    import torch
    payload = torch.load(tmp_path / "ck2" / "ppo_seed0_last.pt", weights_only=True)
    best = json.loads(payload["best_json"])
    assert best["tight_turn_required"] == 1 and len(best["expert_tight"]) == 20
    payload["best_json"] = json.dumps({**best, "expert_tight": best["expert_tight"][:4]})
    torch.save(payload, tmp_path / "four.pt")
    with pytest.raises(ValueError, match="took 4 roads, this run's 20"):
        ppo.train("ppo", 0, out=str(tmp_path / "d2.pt"), resume=str(tmp_path / "four.pt"), **kw, **QUIET)
    for bad in (2, -1, 0.5, float("nan")):
        with pytest.raises(ValueError, match="tight_turn_required"):
            ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"tight_turn_required": bad})


def test_validation_drives_only_redrawn_tracks():
    ctrl = make_controller("clothoid")
    assert common._drive_road(ctrl, {"track": "corners"}, 1, 10.0, 5)["steps"] == 5
    assert common._drive_road(ctrl, None, 1, 10.0, 5)["steps"] == 5  # random by default
    for track in ("paper", "BrandsHatch", 3):
        with pytest.raises(ValueError, match="validation drives a redrawn track"):
            common._drive_road(ctrl, {"track": track}, 1, 10.0, 5)


def test_the_tight_turn_check_is_the_first_four_of_the_requirements_roads(monkeypatch):
    ctrl = make_controller("clothoid")
    seen, real_make_env = [], common.make_env
    monkeypatch.setattr(common, "make_env", lambda config: (seen.append(dict(config)), real_make_env(config))[1])
    roads = common.validate_tight_roads(ctrl, max_steps=15)
    assert len(roads) == common.TIGHT_TURN_ROADS
    # 12 roads of arcs, then 8 of right-angle turns, all at 20 km/h and a 0.2 s delay
    assert [c["track"] for c in seen] == ["random"] * 12 + ["corners"] * 8
    assert all(c["comm_delay_s"] == 0.2 and c["speed_limit_kph"] == 20.0 for c in seen)
    assert [(c["random_min_radius_m"], c["random_max_radius_m"]) for c in seen[12:]] == [(6.0, 6.5)] * 8
    monkeypatch.setattr(common, "make_env", real_make_env)
    assert common.pool(roads[:len(common.VALIDATION_SEEDS)]) == common.validate_tight(ctrl, max_steps=15)
    assert all(r["completed"] is False for r in roads)  # cut episodes are not completed


def test_training_refuses_bad_settings(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="unknown agent"):
        ppo.train("bc-dqn")
    with pytest.raises(ValueError, match="timesteps"):
        ppo.train("ppo", timesteps=0)
    with pytest.raises(ValueError, match="max_wall_s"):
        ppo.train("ppo", max_wall_s=-1)
    monkeypatch.setattr(learned, "MODEL_DIR", tmp_path)
    with pytest.raises(ValueError, match="train it first with `python -m train bc --seed 0`"):
        ppo.train("bc-ppo", timesteps=10)
    with pytest.raises(ValueError, match="checkpoint.*not found"):
        ppo.train("ppo", timesteps=10, resume=str(tmp_path / "none.pt"), progress=False, **QUIET)
    with pytest.raises(ValueError, match="cannot draw"):
        common.train_env_config({"randomize": {"wheelbase_m": [2, 3]}})


def test_training_checks_its_paths_seed_and_env_before_building_anything(tmp_path, monkeypatch):
    """An unwritable --out, --checkpoint-dir or --tensorboard-log, a file that is not a checkpoint, a
    track that does not load, a bad seed or warm-up: each a ValueError naming it, before a model is built."""
    def must_not_build(*args, **kwargs):
        raise AssertionError("a model was built despite a bad argument")

    monkeypatch.setattr(ppo, "build_model", must_not_build)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint")
    (tmp_path / "a-file").write_text("")
    for kwargs, says in (({"out": "/proc/nope/x.pt"}, "--out '/proc/nope/x.pt': '/proc' is not a writable folder"),
                         ({"out": str(tmp_path)}, "is a folder"),
                         ({"checkpoint_dir": str(tmp_path / "a-file" / "c")}, "--checkpoint-dir"),
                         ({"tensorboard_log": "/proc/nope"}, "--tensorboard-log"),
                         ({"resume": str(garbage)}, "not a checkpoint written by python -m train"),
                         ({"config": {"track": "no-such-track"}}, "track"),
                         ({"seed": -1}, "--seed"), ({"critic_warmup": -5}, "critic_warmup")):
        with pytest.raises(ValueError, match=re.escape(says) if "'" in says else says):
            ppo.train("ppo", **{"timesteps": 10, "out": str(tmp_path / "m.pt"), "progress": False, **QUIET, **kwargs})


def test_train_cli_errors_exit_2(tmp_path, capsys):
    from train.__main__ import main
    for argv, says in ((["ppo", "--out", str(tmp_path / "m.zip")], ".pt"), (["bc", "--epochs", "0"], "epochs"),
                       (["nope"], "nope"), (["ppo", "--hyperparams", "gamma=2"], "gamma"),
                       (["ppo", "--env-set", "no_such_key=1"], "no_such_key"),
                       (["ppo", "--env-set", "policy_frequency"], "expected key=value"),
                       (["ppo", "--hyperparams", "gamma=0.9", "--hyperparams", "gamma=0.8"], "twice"),
                       (["residual-ppo", "--env-set", "randomize={\"comm_delay_s\": [0.2, 0.1]}"], "comm_delay_s"),
                       (["ppo", "--selection", "best"], "turn_ratio"),
                       (["ppo", "--env-mix", "{radius: 12}"], "is not JSON"), (["ppo", "--env-mix", "{}"], "env_mix must be a list"),
                       (["ppo", "--env-mix", '[{"random_max_radius_m": 0}, {}]'], "env_mix entry 0"),
                       (["ppo", "--env-mix", "null"], "env_mix must be a list"),
                       (["ppo", "--env-mix", "[{}", ], "is not JSON"),
                       (["ppo", "--env-mix", "[]", "--env-mix", "[]"], "--env-mix given twice"),
                       (["ppo", "--env-set", "preview_offsets_m=[1, 2]"], "the validation roads' env (the defaults)"),
                       (["bc", "--seed", "-1"], "--seed must be an integer"),
                       (["bc", "--out", str(tmp_path)], "--out must name a .pt file"),
                       (["bc", "--out", "/proc/x/b.pt"], "is not a writable folder"),
                       (["export-sb3", "--agent", "residual-ppo", "--out", "r.zip"], "invalid choice: 'residual-ppo'"),
                       (["export-sb3", "--agent", "ppo", "--out", str(tmp_path)], "must name a .zip file"),
                       (["export-sb3", "--agent", "ppo", "--out", "/proc/x/p.zip"], "is not a writable folder")):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        assert says in capsys.readouterr().err


def test_bc_refuses_a_demos_path_that_is_a_file_before_any_work(tmp_path, capsys):
    from train.__main__ import main

    (tmp_path / "afile").write_text("not a dataset")
    with pytest.raises(SystemExit) as e:
        main(["bc", "--demos", str(tmp_path / "afile"), "--out", str(tmp_path / "b.pt")])
    assert e.value.code == 2 and "is a file; name the Minari root folder" in capsys.readouterr().err


def test_a_value_error_after_the_run_began_is_the_runs_failure_not_a_usage_error(tmp_path, capsys, monkeypatch):
    """Once a trainer has logged ``[1/4]`` its arguments were good: a ValueError then (a NaN in training,
    say) exits 1 with the error and no usage line; one before it is still a usage error (exit 2)."""
    from train.__main__ import main

    def fails_late(*args, log=print, **kwargs):
        log("[1/4] 8 training envs")
        raise ValueError("the policy's loss is NaN at step 1234")

    monkeypatch.setattr(ppo, "train", fails_late)
    assert main(["ppo", "--out", str(tmp_path / "m.pt")]) == 1
    err = capsys.readouterr().err
    assert "python -m train ppo: error: the policy's loss is NaN at step 1234" in err and "usage:" not in err
    monkeypatch.setattr(ppo, "train", lambda *a, log=print, **k: (_ for _ in ()).throw(ValueError("bad seed")))
    with pytest.raises(SystemExit) as e:
        main(["ppo", "--out", str(tmp_path / "m.pt")])
    assert e.value.code == 2 and "usage:" in capsys.readouterr().err
    from train import bc
    monkeypatch.setattr(bc, "train", fails_late)
    assert main(["bc", "--out", str(tmp_path / "b.pt")]) == 1
    err = capsys.readouterr().err
    assert "python -m train bc: error: the policy's loss is NaN" in err and "usage:" not in err


def test_training_overrides_are_validated_applied_and_recorded(tmp_path):
    for bad, says in (({"gamma": 1.5}, "gamma must be a number in"), ({"n_epochs": 2.5}, "n_epochs must be an integer"),
                      ({"learning_rate": float("nan")}, "learning_rate"), ({"clip_range": True}, "clip_range"),
                      ({"n_env": 4}, "unknown hyperparameter 'n_env'"), ({"residual_scale": 0.1}, "residual-ppo's"),
                      ({"residual_period_s": 0.1}, "residual_period_s is residual-ppo's")):
        with pytest.raises(ValueError, match=says):
            ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], bad)
    before = json.dumps(ppo.AGENTS, sort_keys=True, default=str)
    got = ppo.apply_hyperparams("residual-ppo", ppo.AGENTS["residual-ppo"],
                                {"gamma": 0.99, "n_epochs": 5.0, "residual_scale": 0.1, "log_std": -2})
    assert got["ppo"] == {**ppo.AGENTS["residual-ppo"]["ppo"], "gamma": 0.99, "n_epochs": 5}
    assert got["residual_scale"] == 0.1 and got["log_std"] == -2.0 and isinstance(got["ppo"]["n_epochs"], int)
    assert json.dumps(ppo.AGENTS, sort_keys=True, default=str) == before  # the recipes are not changed
    # a randomize override changes the ranges it names and keeps the others
    env = ppo.agent_env_config(ppo.AGENTS["ppo"], {"randomize": {"initial_lateral_offset_m": [0.0, 0.0]}})
    want = ppo.agent_env_config(ppo.AGENTS["ppo"])["randomize"]
    assert env["randomize"] == {**want, "initial_lateral_offset_m": [0.0, 0.0]}
    with pytest.raises(ValueError, match="unknown config key"):
        ppo.train("ppo", timesteps=10, config={"no_such_key": 1}, progress=False, **QUIET)
    # (residual-ppo's env mix sets the radii in a quarter of its envs, so --env-set a radius drops the mix)
    side = ppo.train("residual-ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False,
                     out=str(tmp_path / "o.pt"), critic_warmup=10_000, config={"random_max_radius_m": 30.0},
                     hyperparams={"residual_scale": 0.05, "gamma": 0.99, **SHORT_ROLLOUT}, env_mix=[], **QUIET)
    assert side["overrides"] == {"env": {"random_max_radius_m": 30.0}, "env_mix": [],
                                 "hyperparams": {"residual_scale": 0.05, "gamma": 0.99, **SHORT_ROLLOUT}}
    assert side["train_env"]["random_max_radius_m"] == 30.0 and side["residual_scale"] == 0.05
    assert side["settings"]["ppo"]["gamma"] == 0.99 and side["settings"]["env_mix"] == []
    assert make_controller("residual-ppo", model_path=str(tmp_path / "o.pt")).residual_scale == 0.05


def test_anneal_lr_takes_the_learning_rate_linearly_to_zero_at_the_last_step():
    for bad in (0.5, 2, True):
        with pytest.raises(ValueError, match="anneal_lr must be an integer in"):
            ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"anneal_lr": bad})
    lr = common.load_hyperparams()["learning_rate"]
    assert ppo.build_model("ppo", 0, ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], SHORT_ROLLOUT)).lr_schedule(0.25) == lr
    model = ppo.build_model("ppo", 0, ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"anneal_lr": 1, **SHORT_ROLLOUT}))
    assert model.lr_schedule(1.0) == lr and model.lr_schedule(0.25) == pytest.approx(0.25 * lr)
    seen = []
    model.learn(total_timesteps=2 * 8 * 16, callback=lambda *a: seen.append(model.policy.optimizer.param_groups[0]["lr"]) or True)
    # the first rollout at the full rate, the second after an update at half the run, the last update at 0
    assert seen[0] == lr and seen[-1] == pytest.approx(0.5 * lr) and model.policy.optimizer.param_groups[0]["lr"] == 0.0
    model.get_env().close()


def test_net_width_sets_both_hidden_layers_and_the_saved_model_loads_with_them(tmp_path):
    for bad in (3, 513, 64.5, 512.5, True, 10 ** 400, 1e300, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=r"hyperparameter net_width must be an integer in \[4, 512\]"):
            ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"net_width": bad})
    assert ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"net_width": np.int64(32)})["net_width"] == 32
    assert ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"net_width": 64.0})["net_width"] == 64
    with pytest.raises(ValueError, match=r"hyperparameter learning_rate must be a number in \[1e-07, 1\], got 1000"):
        ppo.apply_hyperparams("ppo", ppo.AGENTS["ppo"], {"learning_rate": 10 ** 400})
    with pytest.raises(ValueError, match="net_width: bc-ppo starts from its bc model"):
        ppo.apply_hyperparams("bc-ppo", ppo.AGENTS["bc-ppo"], {"net_width": 128})
    model = ppo.build_model("residual-ppo", 0, ppo.apply_hyperparams(
        "residual-ppo", ppo.AGENTS["residual-ppo"], {"net_width": 24, **SHORT_ROLLOUT}))
    assert [m.out_features for m in model.policy.mlp_extractor.policy_net if hasattr(m, "out_features")] == [24, 24]
    assert model.policy.action_net.weight.abs().max() == 0.0  # still the expert at step 0
    model.get_env().close()
    side = ppo.train("ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False,
                     out=str(tmp_path / "w.pt"), hyperparams={"net_width": 16, **SHORT_ROLLOUT}, **QUIET)
    assert side["net_arch"] == [16, 16] and side["vf_arch"] == [16, 16]
    ctrl = make_controller("ppo", model_path=str(tmp_path / "w.pt"))
    assert [w.shape for w, _ in ctrl.actor.layers] == [(16, 59), (16, 16)]
    actions = []
    rollout(common.make_env({"track": "double-lane-change"}), ctrl, seed=0, max_steps=20, on_step=lambda s: actions.append(s.action))
    assert len(actions) == 20 and np.isfinite(actions).all()


def test_an_env_mix_gives_each_training_env_its_entry_is_validated_and_recorded(tmp_path):
    settings = {**ppo.AGENTS["ppo"], "env_mix": [{"random_max_radius_m": 12.0}, {"random_max_radius_m": 30.0}]}
    venv = ppo.make_vec_env("ppo", 0, 4, settings)
    got = [env.unwrapped.config["random_max_radius_m"] for env in venv.venv.envs]
    venv.close()
    assert got == [12.0, 30.0, 12.0, 30.0]  # env i takes entry i % 2, over the shared config
    assert ppo.agent_env_config(settings)["random_max_radius_m"] == 20.0
    # --env-set applies on top of the mix, to every env; train refuses a key that both set
    assert {ppo.agent_env_config(settings, {"random_max_radius_m": 40.0}, i)["random_max_radius_m"]
            for i in range(4)} == {40.0}
    with pytest.raises(ValueError, match="--env-set random_max_radius_m: env_mix sets it too"):
        ppo.train("ppo", timesteps=10, env_mix=settings["env_mix"], config={"random_max_radius_m": 40.0},
                  progress=False, **QUIET)
    with pytest.raises(ValueError, match="residual-ppo's expert and correction period run at one rate"):
        ppo.train("residual-ppo", timesteps=10, env_mix=[{"policy_frequency": 20}, {}], progress=False, **QUIET)
    for bad, says in ((3, "must be a list"), ([{}] * 3, "3 entries; the 8 training envs take a count that divides 8"),
                      ([{}] * 16, "16 entries"), ([1, {}], "entry 0 must map env-config keys"),
                      ([{"randomize": {"comm_delay_s": [0.1, 0.1]}}], "entry 0 sets randomize"),
                      ([{}, {"no_such_key": 1}], r"env_mix entry 1 \{'no_such_key': 1\}: unknown config key"),
                      ([{"random_max_radius_m": float("nan")}], "random_max_radius_m"),
                      ([{}, {"track": "no-such-track"}], r"env_mix entry 1 .*no-such-track"),
                      ([{}, {"preview_offsets_m": [1.0, 2.0]}], "entry 1 .* every training env must have the same spaces")):
        with pytest.raises(ValueError, match=says):
            ppo.train("ppo", timesteps=10, env_mix=bad, progress=False, **QUIET)
    side = ppo.train("ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False,
                     out=str(tmp_path / "o.pt"), env_mix=[{"random_max_radius_m": 9.0}, {}],
                     hyperparams=SHORT_ROLLOUT, **QUIET)
    assert side["settings"]["env_mix"] == [{"random_max_radius_m": 9.0}, {}]
    assert side["overrides"]["env_mix"] == [{"random_max_radius_m": 9.0}, {}]
    assert side["train_env_mix"] == [{"random_max_radius_m": 9.0}, {}] * 4
    none = ppo.train("ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False,
                     out=str(tmp_path / "n.pt"), env_mix=[], hyperparams=SHORT_ROLLOUT, **QUIET)
    assert none["settings"]["env_mix"] == [] and "train_env_mix" not in none
    # resume refuses a checkpoint of another mix
    ckpt = tmp_path / "ck"
    ppo.train("ppo", 0, timesteps=1, eval_freq=10_000, validation_max_steps=20, progress=False, out=str(tmp_path / "c.pt"),
              checkpoint_dir=str(ckpt), env_mix=[{"random_max_radius_m": 9.0}, {}], hyperparams=SHORT_ROLLOUT, **QUIET)
    with pytest.raises(ValueError, match=r"its run's env_mix was \[\{'random_max_radius_m': 9.0\}, \{\}\], this one's \[\]"):
        ppo.train("ppo", 0, timesteps=2, resume=str(next(ckpt.glob("*.pt"))), progress=False, env_mix=[], **QUIET)



def test_resume_refuses_a_run_of_another_residual_gate():
    settings = ppo.AGENTS["residual-ppo"]
    best = {"validation_reward": common.validation_reward(), "selection": "expert_ratio",
            "env_mix": list(settings["env_mix"]), "expert_roads": [{}] * common.EXPERT_RATIO_ROADS,
            "tight_turn_required": 1, "expert_tight": [{}] * common.TIGHT_TURN_ROADS}
    ppo.check_resume({"best": best}, "c.pt", "expert_ratio", settings)  # both the constant bound
    with pytest.raises(ValueError, match=r"its run's residual_gate was None, this one's 0.02"):
        ppo.check_resume({"best": best}, "c.pt", "expert_ratio", {**settings, "residual_gate": 0.02})
    with pytest.raises(ValueError, match=r"its run's residual_gate was 0.05, this one's None"):
        ppo.check_resume({"best": {**best, "residual_gate": 0.05}}, "c.pt", "expert_ratio", settings)
    ppo.check_resume({"best": {**best, "residual_gate": 0.05}}, "c.pt", "expert_ratio", {**settings, "residual_gate": 0.05})


# -- model files: weights only, hash-checked, shape-checked --------------------------------------------
def test_saving_cleans_up_a_killed_write(tmp_path):
    stale = tmp_path / ".seed0.pt.999999999.abc.tmp"
    stale.write_bytes(b"partial")
    model = bc.build_ppo(0)
    common.save_model(model.policy, tmp_path / "seed0.pt", {"agent": "bc", "observation_shape": [59]})
    assert not stale.exists() and (tmp_path / "seed0.json").is_file()
    load_model(tmp_path / "seed0.pt")


def test_a_checkpoint_write_cleans_up_a_killed_one(tmp_path):
    stale = tmp_path / ".ppo_seed0_last.pt.999999999.abc.tmp"
    stale.write_bytes(b"partial")
    model = bc.build_ppo(0)
    ppo.save_checkpoint(model, tmp_path / "ppo_seed0_last.pt", [], {})
    assert not stale.exists() and (tmp_path / "ppo_seed0_last.pt").is_file()
    checkpoint = ppo.read_checkpoint(tmp_path / "ppo_seed0_last.pt")
    assert checkpoint["curve"] == [] and checkpoint["num_timesteps"] == int(model.num_timesteps)
    ppo.load_checkpoint(model, checkpoint, tmp_path / "ppo_seed0_last.pt")


def test_a_model_beside_a_sidecar_of_another_run_is_refused(model_dir, tmp_path):
    weights = tmp_path / "bc" / "seed0.pt"
    weights.parent.mkdir()
    weights.write_bytes((model_dir / "bc" / "seed0.pt").read_bytes())
    meta = json.loads((model_dir / "bc" / "seed0.json").read_text())
    meta["sha256"] = "0" * 64
    weights.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="does not match its sidecar"):
        load_model(weights)
    with pytest.raises(ValueError, match="not found"):
        load_model(tmp_path / "missing.pt")


def test_a_model_whose_weights_or_sidecar_values_are_bad_is_refused_on_load(model_dir, tmp_path):
    """Forged copies of a model with a matching SHA-256: every bad value is named when it loads, not at
    the first step (a NaN weight, an int tensor, a wrong layer, a bound out of range, a fractional shape)."""
    import hashlib

    import torch

    from agents.learned import BCController, ResidualPPOController

    state = torch.load(model_dir / "bc" / "seed0.pt", weights_only=True)
    meta = json.loads((model_dir / "bc" / "seed0.json").read_text())

    def forge(name, new_state=None, agent="bc", **changes):
        weights = tmp_path / name / "m.pt"
        weights.parent.mkdir()
        torch.save(new_state if new_state is not None else state, weights)
        m = {**meta, "agent": agent, **changes, "sha256": hashlib.sha256(weights.read_bytes()).hexdigest()}
        weights.with_suffix(".json").write_text(json.dumps({k: v for k, v in m.items() if v is not None}))
        return weights

    head = "action_net.weight"
    nan = {**state, head: state[head].clone().fill_(float("nan"))}
    cases = [
        (forge("nan", nan), BCController, "action_net.weight holds a NaN or infinite value"),
        (forge("inf", {**state, "action_net.bias": torch.tensor([float("inf")])}), BCController, "NaN or infinite"),
        (forge("int", {**state, head: state[head].long()}), BCController, "is a torch.int64 tensor"),
        (forge("two", {**state, head: torch.zeros(2, state[head].shape[1]), "action_net.bias": torch.zeros(2)}),
         BCController, "gives 2 actions; the env takes 1"),
        (forge("wide", {**state, head: torch.zeros(1, 7)}), BCController, "not the layers of an MLP"),
        (forge("frac", observation_shape=[59.9]), BCController, "observation_shape must be a list of one positive integer"),
        (forge("noshape", observation_shape=None), BCController, "lacks 'observation_shape'"),
        (forge("envshape", env_observation_shape=[60]), BCController, "differ by -1 entries"),
    ]
    res_meta = json.loads(model_paths("residual-ppo", 0)[1].read_text())
    res_state = torch.load(model_paths("residual-ppo", 0)[0], weights_only=True)
    for value, says in ((1e9, "residual_scale must be a number in"), (-0.5, "in \\[0.001, 1\\]"),
                        ("0.1", "got '0.1'"), (float("nan"), "got nan"), (None, "got None")):
        keys = {k: res_meta[k] for k in ("observation_shape", "env_observation_shape", "net_arch", "observation_mirror",
                                         "residual_period_s", "residual_gate") if k in res_meta}
        w = forge(f"scale{len(cases)}", res_state, agent="residual-ppo", **keys, residual_scale=value)
        cases.append((w, ResidualPPOController, says))
    for weights, cls, says in cases:
        with pytest.raises(ValueError, match=says) as err:
            cls(model_path=weights)
        assert "m.pt" in str(err.value) or "m.json" in str(err.value)
    for seed in (0.5, "0", True, -1, 2 ** 40):
        with pytest.raises(ValueError, match="seed must be an integer"):
            make_controller("bc", seed=seed)


class _Payload:
    def __reduce__(self):
        return (os.system, (f"touch {_Payload.marker}",))


def test_weights_with_a_pickled_payload_do_not_run(tmp_path):
    import hashlib
    import torch

    _Payload.marker = tmp_path / "ran"
    weights = tmp_path / "evil.pt"
    torch.save({"x": _Payload()}, weights)
    weights.with_suffix(".json").write_text(json.dumps({"format": 1, "agent": "bc", "observation_shape": [59],
                                                        "sha256": hashlib.sha256(weights.read_bytes()).hexdigest()}))
    with pytest.raises(ValueError, match="weights-only"):
        load_model(weights)
    assert not _Payload.marker.exists()


def test_model_files_sidecars_and_checkpoints_over_the_size_bound_are_refused_unread(tmp_path, monkeypatch):
    import torch

    weights = tmp_path / "m.pt"
    torch.save({"x": torch.zeros(4)}, weights)
    sidecar = weights.with_suffix(".json")
    sidecar.write_text(json.dumps({"format": 1, "agent": "bc", "observation_shape": [59], "pad": "x" * 4096}))
    monkeypatch.setattr(learned, "MAX_MODEL_BYTES", weights.stat().st_size)
    with pytest.raises(ValueError, match=r"model file .*m.json' is over"):  # the weights pass, the sidecar not
        load_model(weights)
    monkeypatch.setattr(learned, "MAX_MODEL_BYTES", 16)
    with pytest.raises(ValueError, match=r"model file .*m.pt' is over 16 bytes"):
        load_model(weights)
    with pytest.raises(ValueError, match=r"checkpoint .*m.pt' is over 16 bytes"):
        ppo.read_checkpoint(weights)


def test_a_crafted_sb3_zip_is_refused_without_trust(tmp_path):
    _Payload.marker = tmp_path / "ran_zip"
    path = tmp_path / "evil.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"policy_class": {":type:": "<class 'abc.ABCMeta'>",
                                                         ":serialized:": pickle.dumps(_Payload()).hex()}}))
    with pytest.raises(ValueError, match="trust=True"):
        make_controller("sb3", model_path=str(path))
    with pytest.raises(ValueError, match="not found"):  # the issue's reproducer: a .zip given to "ppo"
        make_controller("ppo", model_path=str(path))
    assert not _Payload.marker.exists()
    assert "sb3" not in __import__("agents").ready_controllers()


def test_default_models_are_never_resolved_in_the_working_directory(tmp_path, monkeypatch):
    """A folder holding agents/models/ppo/seed0.pt (+ .json) is not where `eval compare` looks."""
    from agents import ready_controllers

    _Payload.marker = tmp_path / "ran_cwd"
    planted = tmp_path / "untrusted" / "agents" / "models" / "ppo" / "seed0.pt"
    planted.parent.mkdir(parents=True)
    with zipfile.ZipFile(planted, "w") as z:
        z.writestr("data", pickle.dumps(_Payload()))
    planted.with_suffix(".json").write_text(json.dumps({"format": 1, "agent": "ppo", "observation_shape": [59]}))
    package = Path(learned.__file__).resolve().parent / "models"
    monkeypatch.setattr(learned, "MODEL_DIR", tmp_path / "package-models")  # a package without models
    monkeypatch.chdir(planted.parents[3])
    assert model_paths("ppo", 0)[0] == tmp_path / "package-models" / "ppo" / "seed0.pt"
    assert "ppo" not in ready_controllers()
    with pytest.raises(ValueError, match="package-models"):
        make_controller("ppo")
    assert not _Payload.marker.exists()
    monkeypatch.undo()
    assert model_paths("ppo", 0)[0].parent.parent == package  # the default: inside the installed package


def test_export_to_sb3_loads_with_ppo_load_and_evaluate_policy(model_dir, tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.env_util import make_vec_env

    model = to_sb3(model_dir / "bc" / "seed0.pt")
    model.save(tmp_path / "bc.zip")
    loaded = PPO.load(tmp_path / "bc.zip", device="cpu")
    venv = make_vec_env(lambda: common.make_env({"track": "straight", "speed_limit_kph": 30}), n_envs=1)
    mean, _ = evaluate_policy(loaded, venv, n_eval_episodes=1)
    assert np.isfinite(mean)
    ctrl = make_controller("sb3", model_path=str(tmp_path / "bc.zip"), trust=True)  # the explicit opt-in
    obs = np.zeros(59, np.float32)
    assert ctrl.policy_action(obs) == pytest.approx(
        make_controller("bc", model_path=str(model_dir / "bc" / "seed0.pt")).policy_action(obs), abs=1e-6)


def test_an_sb3_zip_of_another_shape_names_the_zip_not_a_sidecar(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO

    class Grid(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (2, 3), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

        def reset(self, seed=None, options=None):
            return np.zeros((2, 3), np.float32), {}

        def step(self, action):
            return np.zeros((2, 3), np.float32), 0.0, True, False, {}

    PPO("MlpPolicy", Grid(), n_steps=8, batch_size=8, device="cpu").save(tmp_path / "grid.zip")
    with pytest.raises(ValueError, match=r"the zip's observation space must be 1-D, got shape \(2, 3\)"):
        make_controller("sb3", model_path=str(tmp_path / "grid.zip"), trust=True)


def test_a_nan_or_misshapen_observation_is_a_named_error(model_dir):
    ctrl = make_controller("bc", model_path=str(model_dir / "bc" / "seed0.pt"))
    obs = np.zeros(59, np.float32)
    obs[7] = np.nan
    with pytest.raises(ValueError, match="observation entry 7"):
        ctrl.policy_action(obs)
    with pytest.raises(ValueError, match=r"shape \(59,\).*\(60,\)"):
        ctrl.policy_action(np.zeros(60))
    with pytest.raises(ValueError, match=r"reads observations of shape \(59,\), the env gives \(63,\)"):
        ctrl.check_observation((63,))


def test_compare_refuses_a_model_whose_shape_differs_before_running(model_dir, monkeypatch):
    from eval import plan

    monkeypatch.setattr(learned, "MODEL_DIR", model_dir)
    with pytest.raises(ValueError, match=r"shape \(59,\), the env gives \(63,\)"):
        plan.plan_comparison(["paper"], [10], ["bc"], overrides={"preview_offsets_m": [1, 2, 4, 6, 8, 10, 12, 15, 20, 25]})
    with pytest.raises(ValueError, match="no 'ppo' model for seed 0.*python -m train ppo --seed 0"):
        plan.plan_comparison(["paper"], [10], ["ppo"])
    p = plan.plan_comparison(["paper"], [10], ["bc", "clothoid"])
    assert [(s.controller, s.model_seed) for s in p.specs] == [("bc", 0), ("clothoid", None)]


def test_bootstrap_interval_of_the_mean():
    from eval.table import bootstrap_ci

    m, lo, hi = bootstrap_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and 1.0 <= lo < 2.0 < hi <= 3.0
    assert bootstrap_ci([1.0, 2.0, 3.0]) == (m, lo, hi)  # seeded
    assert bootstrap_ci([4.0]) == (4.0, 4.0, 4.0)


def test_hyperparameters_are_rl_zoo3_yaml():
    hp = common.load_hyperparams()
    assert hp["policy"] == "MlpPolicy" and hp["policy_kwargs"]["net_arch"]["pi"] == [64, 64]
    assert hp["env_kwargs"]["config"]["track"] == "random"


# -- the shipped models ------------------------------------------------------------------------------
def test_models_are_shipped_for_every_agent_and_three_seeds():
    for agent in AGENTS:
        assert len(shipped_seeds(agent)) >= 3, agent
        for seed in shipped_seeds(agent):
            weights, sidecar = model_paths(agent, seed)
            assert weights.stat().st_size <= 1_000_000
            meta = json.loads(sidecar.read_text())
            assert meta["command"] and meta["versions"] and meta["curve"] and meta["times"]["wall_s"] > 0
            if agent in ppo.AGENTS:  # a PPO run: ended by its step cap, not by the machine's speed
                assert not meta["stopped_by_budget"] and meta["trained_timesteps"] >= meta["settings"]["timesteps"], (agent, seed)
                assert meta["settings"]["timesteps"] == ppo.AGENTS[agent]["timesteps"], (agent, seed)


def test_the_shipped_curves_were_measured_under_the_present_reward():
    """So the rank check ranks their checkpoints (a reward key added off by default must not make them
    look measured under another reward: :func:`train.common.validation_reward` leaves such keys out)."""
    now = common.validation_reward()
    assert "reward_lateral_turn_scale_m" not in now and "reward_turn_window_m" not in now  # off by default
    for agent in AGENTS:
        for seed in shipped_seeds(agent):
            meta = json.loads(model_paths(agent, seed)[1].read_text())
            assert meta["validation_reward"] == now, (agent, seed)


@pytest.mark.parametrize("agent, seed", [(a, k) for a in AGENTS for k in range(3)])
def test_every_shipped_model_loads_acts_deterministically_and_completes_paper(agent, seed):
    env = common.make_env({"track": "paper", "speed_limit_kph": 10})
    actions = []
    ep = rollout(env, make_controller(agent, seed=seed), seed=0, on_step=lambda s: actions.append(float(s.action[0])))
    again = []
    rollout(env, make_controller(agent, seed=seed), seed=0, max_steps=200,
            on_step=lambda s: again.append(float(s.action[0])))
    assert again == actions[:200]  # deterministic
    assert ep.completed, (agent, seed)


def test_rank_check_drives_the_shipped_model_of_a_curve_measured_under_another_reward(model_dir, tmp_path):
    """The fixture's bc model records the reward its curve was measured under; a copy whose sidecar
    names another reward (or none, as sidecars written before the field) is driven now instead."""
    from train import curves

    side = json.loads((model_dir / "bc" / "seed0.json").read_text())
    assert side["validation_reward"] == common.validation_reward()
    assert common.validation_reward()["reward_lateral_scale_m"] == 0.001
    models = tmp_path / "models"
    (models / "bc").mkdir(parents=True)
    for seed, reward in ((0, side["validation_reward"]), (1, {**side["validation_reward"], "reward_lateral_scale_m": 0.03})):
        (models / "bc" / f"seed{seed}.pt").write_bytes((model_dir / "bc" / "seed0.pt").read_bytes())
        (models / "bc" / f"seed{seed}.json").write_text(json.dumps({**side, "validation_reward": reward,
                                                                    "curve": [{**side["curve"][0], "completed": 1.0}]}))
    result = curves.rank_check(curves.load_curves(models), models, classical=("clothoid", "pure-pursuit"),
                               max_steps=300)
    assert result["stale"] == ["bc/seed1"]
    assert [p["who"] for p in result["points"]] == ["clothoid", "pure-pursuit", "bc/seed0@0",
                                                    "bc/seed1 (shipped, driven now)"]
    assert result["reward"] == common.validation_reward() and -1.0 <= result["spearman"] <= 1.0


def test_load_curves_reads_seed_sidecars_only_and_names_a_bad_one(tmp_path, capsys):
    from train import curves
    from train.__main__ import main as train_main

    models = tmp_path / "models"
    (models / "ppo").mkdir(parents=True)
    (models / "ppo" / "seed0.json").write_text(json.dumps({"curve": [{"timesteps": 0, "rms_lateral_m": 0.5}]}))
    (models / "ppo" / "seedx.json").write_text("not a sidecar")  # not seed<k>.json: left alone
    assert list(curves.load_curves(models)) == ["ppo"] and list(curves.load_curves(models)["ppo"]) == [0]
    for text in ("{half", json.dumps({"curve": [{"timesteps": 0}]}), json.dumps([1]),
                 json.dumps({"curve": [{"timesteps": "0", "rms_lateral_m": 0.5}]}),
                 json.dumps({"curve": [{"timesteps": 0, "rms_lateral_m": float("nan")}]})):
        (models / "ppo" / "seed1.json").write_text(text)
        with pytest.raises(ValueError, match="seed1.json"):
            curves.load_curves(models)
        with pytest.raises(SystemExit) as exc:
            train_main(["curves", "--models", str(models), "--out", str(tmp_path / "out"), "--no-rank"])
        assert exc.value.code == 2 and "seed1.json" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_env_mix_nested_too_deeply_exits_2(capsys):
    from train.__main__ import main as train_main

    with pytest.raises(SystemExit) as exc:
        train_main(["ppo", "--env-mix", "[" * 50_000 + "]" * 50_000, "--timesteps", "1"])
    assert exc.value.code == 2 and "nested too deeply" in capsys.readouterr().err
