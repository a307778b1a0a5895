"""The built wheel works on its own: installed into a fresh venv and run from an empty folder, it
finds the real circuits and loads the shipped learned models.

The project is built as a wheel and installed (``pip install --no-deps``) into a new venv, which
takes its third-party dependencies from this test run's environment through a ``.pth`` line (so
the test needs no network and no second torch). Nothing of the source tree is importable there:
the checks assert that every package comes from the venv's own site-packages.
"""
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = textwrap.dedent("""
    import os, sys
    import gymnasium as gym
    import numpy as np
    import agents, envs, eval, train, clothoid
    from agents import make_controller, rollout
    site = sys.argv[1]
    for mod in (agents, envs, eval, train, clothoid):
        assert mod.__file__.startswith(site), (mod.__name__, mod.__file__)
    env = gym.make(envs.ENV_ID, config={"track": "Norisring", "speed_limit_kph": 20})
    assert env.unwrapped.path.loop and env.unwrapped.path.length > 2000
    for name in ("ppo", "bc", "bc-ppo", "residual-ppo"):
        episode = rollout(env, make_controller(name, seed=0), seed=0, max_steps=200)
        assert episode.steps == 200 and not episode.terminated, name
    from train.common import load_hyperparams
    assert load_hyperparams()["policy"] == "MlpPolicy"
    print("wheel ok", os.getcwd())
""")


def test_the_wheel_runs_from_a_fresh_venv(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist),
                    str(ROOT)], check=True, cwd=tmp_path, capture_output=True)
    wheels = list(dist.glob("*.whl"))
    assert len(wheels) == 1
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheels[0])],
                   check=True, capture_output=True)
    # third-party packages from this environment, placed after the venv's own site-packages
    (site / "zz_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run_dir = tmp_path / "empty"
    run_dir.mkdir()
    result = subprocess.run([str(py), "-I", "-c", CHECK, str(site)], cwd=run_dir, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "wheel ok" in result.stdout
    for data in ("envs/data/tracks/Norisring.csv", "envs/data/tracks/LICENSE", "envs/data/tracks/README.md",
                 "agents/models/ppo/seed0.pt", "agents/models/residual-ppo/seed0.json",
                 "train/hyperparams/ppo.yml"):
        assert (site / data).is_file(), data
