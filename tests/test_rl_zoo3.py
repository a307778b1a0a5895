"""rl-zoo3 trains a PPO on lane-following-v0 from the project's hyperparameter file (a smoke run)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("rl_zoo3")


def test_rl_zoo3_trains_from_the_yaml(tmp_path):
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "lane-following-v0", "--gym-packages",
           "envs", "-conf", str(ROOT / "train" / "hyperparams" / "ppo.yml"), "-n", "4096", "--seed", "0",
           "-f", str(tmp_path / "logs"), "--eval-freq", "-1", "--n-eval-envs", "1", "--vec-env", "dummy",
           "-params", "n_envs:2"]
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen", "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    result = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert list((tmp_path / "logs").rglob("lane-following-v0.zip"))
