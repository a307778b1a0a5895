"""Learning curves of the shipped models, the reward's rank check, and export to SB3.

``python -m train curves [--models DIR] [--out DIR] [--no-rank]`` draws, per agent, the validation
RMS lateral error against env steps, one line per seed (from the sidecars' ``curve``), into
``OUT/learning_curves.png``, and checks that the reward ranks trackers as their RMS lateral error
does: on the validation roads, the classical controllers and every checkpoint of every curve are
ranked by mean step reward and by RMS lateral error; the Spearman correlation of the two rankings
(reward against minus the error) is printed and written to ``OUT/rank_check.json``. A curve whose
rewards were measured under another reward than the env's present one is replaced by its shipped
model, driven now (:func:`rank_check`).

``python -m train export-sb3 --agent A --seed S --out FILE.zip`` writes a shipped model as a
stable-baselines3 ``.zip`` (for ``PPO.load`` + ``evaluate_policy`` or ``rl_zoo3.enjoy``).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from train import common

CLASSICAL = ("clothoid", "pure-pursuit", "stanley", "mpc")


def _number(value: Any) -> bool:
    """A finite int or float (not a bool, a string or NaN)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def load_curves(models: Optional[Path] = None) -> Dict[str, Dict[int, Dict[str, Any]]]:
    """``{agent: {seed: sidecar}}`` of every model under ``models`` (default: the package's): the
    ``<agent>/seed<k>.json`` files, read by the bounded :func:`eval.io.read_json`; ``ValueError``
    naming a file that is not a sidecar with a curve (a list of validations, each with its
    ``timesteps`` and ``rms_lateral_m``)."""
    from agents.learned import AGENTS, MODEL_DIR
    from eval.io import read_json

    models = Path(models) if models else MODEL_DIR
    out: Dict[str, Dict[int, Dict[str, Any]]] = {}
    for agent in AGENTS:
        for side in sorted((models / agent).glob("seed*.json")):
            if not side.stem[4:].isdigit():  # seed<k>.json only
                continue
            doc = read_json(side)
            curve = doc.get("curve", []) if isinstance(doc, dict) else None
            if not isinstance(curve, list) or not all(isinstance(r, dict) and _number(r.get("timesteps"))
                                                      and _number(r.get("rms_lateral_m")) for r in curve):
                raise ValueError(f"{str(side)!r} is not a model sidecar with a learning curve (a list of rows, "
                                 f"each with a number of timesteps and an rms_lateral_m)")
            out.setdefault(agent, {})[int(side.stem[4:])] = doc
    return out


def plot_curves(curves: Dict[str, Dict[int, Dict[str, Any]]], path: Path,
                expert_rms_m: Optional[float] = None) -> Path:
    """One panel per agent: validation RMS lateral error (m) against env steps, one line per seed;
    the clothoid expert's figure on the same roads as a dashed line when given."""
    from matplotlib.figure import Figure

    from eval.io import atomic_write

    agents = list(curves)
    fig = Figure(figsize=(4.0 * max(1, len(agents)), 3.4), layout="constrained")
    axes = fig.subplots(1, max(1, len(agents)), squeeze=False)[0]
    for ax, agent in zip(axes, agents):
        for seed, side in sorted(curves[agent].items()):
            rows = side.get("curve", [])
            ax.plot([r["timesteps"] for r in rows], [r["rms_lateral_m"] for r in rows], marker="o", ms=3,
                    label=f"seed {seed}")
        if expert_rms_m is not None:
            ax.axhline(expert_rms_m, color="k", ls="--", lw=1, label="clothoid expert")
        ax.set_title(agent if agent != "bc" else "bc (after cloning)")
        ax.set_xlabel("env steps")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))  # 1e5 or 1e6 beside the axis, not 6-digit labels
        ax.set_ylabel("validation RMS lateral error (m)")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    return path


def rank_check(curves: Dict[str, Dict[int, Dict[str, Any]]], models: Optional[Path] = None,
               classical: Sequence[str] = CLASSICAL, max_steps: Optional[int] = None) -> Dict[str, Any]:
    """Spearman correlation of mean step reward and minus RMS lateral error over the validation roads.

    The points: each of ``classical`` (driven now), and every completed checkpoint of every curve
    whose rewards were measured under the env's present reward (the sidecar's ``validation_reward``,
    :func:`train.common.validation_reward`). A curve measured under another reward (or not known to
    be) is left out, and its shipped model is driven now instead (``stale`` names them). ``models``:
    the folder ``curves`` was read from (default: the package's). ``max_steps`` cuts each episode
    (smoke tests).
    """
    from scipy.stats import spearmanr

    from agents import make_controller
    from agents.learned import model_paths

    reward_now = common.validation_reward()
    points: List[Dict[str, Any]] = []
    stale: List[str] = []
    for name in classical:
        try:
            ctrl = make_controller(name)
        except ValueError:
            continue
        points.append({"who": name, **common.validate(ctrl, max_steps=max_steps)})
    for agent, seeds in curves.items():
        for seed, side in seeds.items():
            if side.get("validation_reward") != reward_now:
                stale.append(f"{agent}/seed{seed}")
                ctrl = make_controller(agent, model_path=model_paths(agent, seed, models)[0])
                points.append({"who": f"{agent}/seed{seed} (shipped, driven now)",
                               **common.validate(ctrl, max_steps=max_steps)})
                continue
            for row in side.get("curve", []):
                if row.get("completed") == 1.0:  # an episode cut short has a short return, not a worse one
                    points.append({"who": f"{agent}/seed{seed}@{row['timesteps']}", **row})
    reward = np.array([p["mean_step_reward"] for p in points])
    rms = np.array([p["rms_lateral_m"] for p in points])
    rho = float(spearmanr(reward, -rms).statistic) if len(points) > 2 else float("nan")
    return {"spearman": rho, "n": len(points), "reward": reward_now, "stale": stale,
            "points": [{k: p[k] for k in ("who", "rms_lateral_m", "mean_step_reward")} for p in points]}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--models", default=None, metavar="DIR", help="models folder (default: the package's)")
    parser.add_argument("--out", default="results/curves", metavar="DIR", help="default: results/curves")
    parser.add_argument("--no-rank", action="store_true", help="skip the rank check (it drives the validation roads)")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from eval.io import atomic_write

    try:
        curves = load_curves(args.models)
    except (OSError, ValueError) as exc:
        args.parser.error(str(exc))
    if not curves:
        args.parser.error("no models found; train them with `make train`")
    out = Path(args.out)
    from agents import make_controller

    if not args.no_rank:
        result = rank_check(curves, args.models)
        expert = next(p["rms_lateral_m"] for p in result["points"] if p["who"] == "clothoid")
    else:
        expert = common.validate(make_controller("clothoid"))["rms_lateral_m"]
    print(f"wrote {plot_curves(curves, out / 'learning_curves.png', expert)}")
    if not args.no_rank:
        text = json.dumps(result, indent=1) + "\n"
        atomic_write(out / "rank_check.json", lambda fh: fh.write(text))
        print(f"rank check: Spearman {result['spearman']:.3f} over {result['n']} controllers and checkpoints "
              f"(mean step reward against minus RMS lateral error)")
        if result["stale"]:
            print(f"  curves measured under another reward, their shipped models driven instead: "
                  f"{', '.join(result['stale'])}")
    return 0


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    from agents.learned import AGENTS

    # residual-ppo's SB3 policy is a correction to the clothoid expert and does not drive the env alone
    parser.add_argument("--agent", required=True, choices=[a for a in AGENTS if a != "residual-ppo"],
                        help="not residual-ppo: its policy is a correction to the clothoid expert, which an SB3 "
                             "policy alone cannot drive (use make_controller('residual-ppo'))")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, metavar="FILE.zip", help="an SB3 .zip (a cloudpickle file)")
    parser.set_defaults(func=export_main)


def export_main(args: argparse.Namespace) -> int:
    from agents.learned import model_paths, to_sb3
    from eval.io import atomic_write

    from eval.io import check_writable_folder

    out = Path(args.out)
    try:
        if not out.name.endswith(".zip") or out.is_dir():
            raise ValueError(f"--out must name a .zip file (SB3's format), got {args.out!r}")
        check_writable_folder(out.parent, "--out", out)
        model = to_sb3(model_paths(args.agent, args.seed)[0])
    except ValueError as exc:
        args.parser.error(str(exc))
    atomic_write(out, lambda fh: model.save(fh), binary=True)
    print(f"wrote {args.out}")
    return 0
