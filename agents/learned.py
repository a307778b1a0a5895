"""The learned controllers: PPO from scratch, behaviour cloning, cloning then PPO, residual PPO.

Each is a name in :func:`agents.make_controller` and drives the env through the same adapter as the
classical controllers; it reads the env's observation (not ``state``)::

    ctrl = make_controller("residual-ppo", seed=1)    # agents/models/residual-ppo/seed1.pt (+ .json)
    episode = rollout(env, ctrl, seed=0)

===============  ==================================================================================
name             policy
===============  ==================================================================================
``ppo``          PPO from scratch (no demonstrations): ``python -m train ppo``
``bc``           behaviour cloning of the clothoid expert: ``python -m train bc``
``bc-ppo``       ``bc``'s policy, then PPO fine-tuning: ``python -m train bc-ppo``
``residual-ppo`` the clothoid expert's action plus a PPO correction bounded by ``residual_scale``
                 (fraction of full steering), decided every ``residual_period_s`` and held in
                 between: ``python -m train residual-ppo``
===============  ==================================================================================

**Model files hold weights and plain data only.** A model is a ``.pt`` file of tensors (the SB3
``ActorCriticPolicy``'s ``state_dict``), loaded with ``torch.load(weights_only=True)``, and a JSON
sidecar with the architecture, the observation shape, the training record and the ``.pt``'s SHA-256,
checked on load (a model beside a sidecar of another run is refused). The policy's actor is rebuilt
from these and evaluated in NumPy; nothing is unpickled. :func:`to_sb3` rebuilds a full SB3 ``PPO``
from them (for fine-tuning, ``PPO.save``, ``rl_zoo3.enjoy`` or ``evaluate_policy``).

Foreign SB3 ``.zip`` files are pickles: SB3 unpickles their ``data`` member with cloudpickle, which
can run arbitrary code. :func:`load_sb3_zip` loads one only with ``trust=True``, for files the user
vouches for. No command line loads a foreign ``.zip`` (``eval compare`` and ``train`` read the
weights-only models), so there is no flag for it.

Default models are resolved inside the installed package only (:data:`MODEL_DIR`), never in the
working directory.
"""
from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from agents.base import Controller
from envs.vehicle import MAX_COMM_DELAY_S, VehicleState

#: The shipped models: ``MODEL_DIR / <agent> / seed<k>.pt`` and ``.json``.
MODEL_DIR = Path(__file__).resolve().parent / "models"
#: The learned agents, in the order the tables list them.
AGENTS = ("ppo", "bc", "bc-ppo", "residual-ppo")
#: Version of the model file format (the sidecar's ``format``).
MODEL_FORMAT = 1
#: Bytes a model's ``.pt``, its sidecar or a training checkpoint may have (the shipped ones are far
#: smaller); a larger file is refused unread.
MAX_MODEL_BYTES = 64 * 1024 * 1024
ACTIVATIONS = ("tanh", "relu")
PathLike = Union[str, os.PathLike]


def model_paths(agent: str, seed: int = 0, directory: Optional[PathLike] = None) -> Tuple[Path, Path]:
    """``(weights .pt, sidecar .json)`` of ``agent``'s model for training ``seed`` (in the package by default)."""
    base = MODEL_DIR if directory is None else Path(directory)
    stem = base / agent / f"seed{int(seed)}"
    return stem.with_suffix(".pt"), stem.with_suffix(".json")


def shipped_seeds(agent: str, directory: Optional[PathLike] = None) -> List[int]:
    """The training seeds with a model of ``agent`` (in the package by default), in order."""
    base = (MODEL_DIR if directory is None else Path(directory)) / agent
    seeds = []
    for p in base.glob("seed*.pt"):
        tail = p.stem[4:]
        if tail.isdigit() and p.with_suffix(".json").is_file():
            seeds.append(int(tail))
    return sorted(seeds)


def sha256_file(path: PathLike) -> str:
    """A file's SHA-256 (64 hex digits), read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_model(weights: PathLike, sidecar: Optional[PathLike] = None) -> Tuple[Dict[str, np.ndarray], Dict[str, Any]]:
    """``(state_dict as float64 arrays, sidecar dict)`` of a model, weights-only.

    Raises:
        ValueError: a missing file, a sidecar that does not describe these weights (SHA-256), a bad
            format, or weights that are not a plain tensor dict.
    """
    import torch

    weights = Path(weights)
    sidecar = weights.with_suffix(".json") if sidecar is None else Path(sidecar)
    for p in (weights, sidecar):
        if not p.is_file():
            raise ValueError(f"model file {str(p)!r} not found")
    for p in (weights, sidecar):
        if p.stat().st_size > MAX_MODEL_BYTES:
            raise ValueError(f"model file {str(p)!r} is over {MAX_MODEL_BYTES} bytes")
    try:
        meta = json.loads(sidecar.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"model sidecar {str(sidecar)!r} is not JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise ValueError(f"model sidecar {str(sidecar)!r} is not a format-{MODEL_FORMAT} model description")
    digest = sha256_file(weights)
    if meta.get("sha256") != digest:
        raise ValueError(f"model {str(weights)!r} does not match its sidecar {str(sidecar)!r} (SHA-256 "
                         f"{digest[:12]}... against {str(meta.get('sha256'))[:12]}...): a write was interrupted, "
                         f"or the files come from different runs")
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as exc:  # weights_only refuses anything but tensors and plain containers
        raise ValueError(f"cannot load the weights {str(weights)!r} weights-only: {type(exc).__name__}: {exc}") from None
    if not isinstance(state, Mapping) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"weights {str(weights)!r} are not a dict of tensors")
    for name, value in state.items():
        if not value.is_floating_point():
            raise ValueError(f"weights {str(weights)!r}: {name} is a {value.dtype} tensor, not a real floating-point one")
    return {k: v.detach().double().numpy() for k, v in state.items()}, meta


def _shape(meta: Mapping[str, Any], key: str, default: Any = None, source: str = "the sidecar") -> Tuple[int, ...]:
    """A sidecar's observation shape ``key``: a list of one positive integer (``ValueError`` naming it
    and ``source``, where the shape came from)."""
    value = meta.get(key, default)
    if value is None:
        raise ValueError(f"{source} lacks {key!r}")
    if (not isinstance(value, (list, tuple)) or len(value) != 1
            or not all(isinstance(n, int) and not isinstance(n, bool) and 0 < n <= 100_000 for n in value)):
        raise ValueError(f"{source}'s {key} must be a list of one positive integer, got {value!r:.80}")
    return tuple(value)


def check_mirror(mirror: Any, shape: Tuple[int, ...]) -> Optional[np.ndarray]:
    """A sidecar's ``observation_mirror`` as an array of +-1 of the observation's ``shape`` (None: absent).

    A model with one is odd under that map (``MLPActor``; ``train.ppo``'s ``residual_mirror``).

    Raises:
        ValueError: not a list of +1 / -1 entries, one per observation entry.
    """
    if mirror is None:
        return None
    arr = np.asarray(mirror, dtype=object)
    if arr.ndim != 1 or arr.shape != tuple(shape) or not all(v in (1, -1) and not isinstance(v, bool) for v in arr):
        raise ValueError(f"the sidecar's observation_mirror must be a list of {tuple(shape)[0] if shape else 0} "
                         f"entries, each +1 or -1 (one per observation entry), got {mirror!r:.120}")
    return arr.astype(np.float64)


class MLPActor:
    """The deterministic action of an SB3 ``MlpPolicy`` (the Gaussian's mean), in NumPy.

    ``a = action_net(act(W_n ... act(W_1 obs + b_1) ...))`` with the layers of
    ``mlp_extractor.policy_net`` in order; input shape (obs_dim,), output shape (1,) unclipped.
    """

    def __init__(self, state: Mapping[str, np.ndarray], activation: str = "tanh",
                 mirror: Optional[np.ndarray] = None) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
        idx = sorted({int(k.split(".")[2]) for k in state if k.startswith("mlp_extractor.policy_net.")
                      and k.endswith(".weight")})
        try:
            self.layers = [(state[f"mlp_extractor.policy_net.{i}.weight"], state[f"mlp_extractor.policy_net.{i}.bias"])
                           for i in idx]
            self.head = (state["action_net.weight"], state["action_net.bias"])
        except KeyError as exc:
            raise ValueError(f"the weights lack {exc.args[0]!r}: not an SB3 MlpPolicy state_dict") from None
        width = None
        for name, value in state.items():
            if not np.all(np.isfinite(value)):  # here, so that every source is checked (a file, a policy, a zip)
                raise ValueError(f"the weights' {name} holds a NaN or infinite value")
        for name, (w, b) in [*((f"mlp_extractor.policy_net.{i}", layer) for i, layer in zip(idx, self.layers)),
                             ("action_net", self.head)]:
            if w.ndim != 2 or b.shape != (w.shape[0],) or (width is not None and w.shape[1] != width):
                raise ValueError(f"the weights' {name} has weight {w.shape} and bias {b.shape}, after a layer of "
                                 f"{width} units: not the layers of an MLP")
            width = w.shape[0]
        if self.head[0].shape[0] != 1:
            raise ValueError(f"the weights' action_net gives {self.head[0].shape[0]} actions; the env takes 1")
        self.activation = np.tanh if activation == "tanh" else (lambda z: np.maximum(z, 0.0))
        self.input_dim = int((self.layers[0][0] if self.layers else self.head[0]).shape[1])
        self.mirror = None if mirror is None else np.asarray(mirror, dtype=np.float64)

    def latent(self, obs: np.ndarray) -> np.ndarray:
        """The hidden layers' output for ``obs``, shape (last hidden width,)."""
        h = np.asarray(obs, dtype=np.float64)
        for w, b in self.layers:
            h = self.activation(w @ h + b)
        return h

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        h = self.latent(obs)
        if self.mirror is not None:  # odd under the mirror: latent(obs) - latent(mirror * obs)
            h = h - self.latent(self.mirror * obs)
        w, b = self.head
        return w @ h + b


class LearnedController(Controller):
    """Steering from a learned policy (its mean action, clipped to the action space).

    Args:
        seed: which shipped training seed to load (``agents/models/<name>/seed<seed>.pt``).
        model_path: a ``.pt`` model written by ``python -m train`` (its ``.json`` beside it) instead.

    Raises:
        ValueError: the model does not exist (the message names the command that trains it), does
            not load, or is a model of another agent.
    """

    name = "learned"
    #: The env config values the observation layout covers (the sweep refuses grids beyond).
    config_range = {"comm_delay_s": (0.0, MAX_COMM_DELAY_S)}
    #: Inputs the policy reads beyond the env's observation.
    EXTRA_INPUTS = 0
    #: Where the model's shapes come from, as its errors name it.
    SOURCE = "the sidecar"

    def __init__(self, seed: int = 0, model_path: Optional[PathLike] = None) -> None:
        super().__init__()
        check_seed(seed)
        if model_path is None:
            weights, sidecar = model_paths(self.name, seed)
            if not weights.is_file():
                raise ValueError(f"no {self.name!r} model for seed {seed} ({str(weights)!r} not found); train it "
                                 f"with `python -m train {self.name} --seed {seed}` or `make train`")
        else:
            weights, sidecar = Path(model_path), Path(model_path).with_suffix(".json")
        state, meta = load_model(weights, sidecar)
        if meta.get("agent") != self.name:
            raise ValueError(f"{str(weights)!r} is a {meta.get('agent')!r} model, not {self.name!r}")
        try:
            self._init(state, meta)
        except ValueError as exc:  # a bad sidecar value: say which model's
            raise ValueError(f"{str(sidecar)!r}: {exc}") from None
        self.model_path = weights

    def _init(self, state: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
        self.meta = dict(meta)
        self.observation_shape = _shape(meta, "observation_shape", source=self.SOURCE)
        self.actor = MLPActor(state, meta.get("activation", "tanh"),
                              check_mirror(meta.get("observation_mirror"), self.observation_shape))
        #: the env observation this model reads (the residual's input adds the expert action)
        self.env_observation_shape = _shape(meta, "env_observation_shape", meta["observation_shape"], self.SOURCE)
        if self.actor.input_dim != self.observation_shape[0]:
            raise ValueError(f"the weights take {self.actor.input_dim} inputs, {self.SOURCE} says "
                             f"{self.observation_shape}")
        extra = self.observation_shape[0] - self.env_observation_shape[0]
        if extra != self.EXTRA_INPUTS:
            raise ValueError(f"{self.SOURCE}'s observation_shape {self.observation_shape} and env_observation_shape "
                             f"{self.env_observation_shape} differ by {extra} entries; a {self.name!r} model's "
                             f"differ by {self.EXTRA_INPUTS}")

    @classmethod
    def ready(cls) -> bool:
        """Whether the shipped model of seed 0 exists (so ``make_controller(name)`` works)."""
        return model_paths(cls.name, 0)[0].is_file()

    @classmethod
    def from_policy(cls, policy, meta: Mapping[str, Any]) -> "LearnedController":
        """A controller on an SB3 policy in memory (training's validation), with its architecture ``meta``."""
        self = cls.__new__(cls)
        Controller.__init__(self)
        self._init({k: v.detach().double().cpu().numpy() for k, v in policy.state_dict().items()}, meta)
        self.model_path = None
        return self

    def check_observation(self, shape: Tuple[int, ...]) -> None:
        """``ValueError`` naming both shapes when the env's observation is not the one this model reads."""
        if tuple(shape) != self.env_observation_shape:
            raise ValueError(f"the {self.name!r} model reads observations of shape {self.env_observation_shape}, "
                             f"the env gives {tuple(shape)} (preview_offsets_m changes the shape)")

    def policy_action(self, observation: Optional[np.ndarray]) -> float:
        """The policy's mean action for ``observation``, clipped to [-1, 1] (``ValueError`` on a bad one)."""
        if observation is None:
            raise ValueError(f"the {self.name!r} controller reads the env's observation; got None")
        obs = np.asarray(observation, dtype=np.float64).reshape(-1)
        if obs.shape != self.observation_shape:
            raise ValueError(f"the {self.name!r} model reads observations of shape {self.observation_shape}, "
                             f"got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            bad = int(np.flatnonzero(~np.isfinite(obs))[0])
            raise ValueError(f"observation entry {bad} is {obs[bad]!r}: the {self.name!r} policy needs finite input")
        a = float(self.actor(obs)[0])
        return 1.0 if a > 1.0 else (-1.0 if a < -1.0 else a)

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        command = self.params.action_to_steering_wheel([self.policy_action(observation)])
        self.last_command = command
        return command


class PPOController(LearnedController):
    """PPO from scratch, no demonstrations (``python -m train ppo``)."""

    name = "ppo"


class BCController(LearnedController):
    """Behaviour cloning of the clothoid expert (``python -m train bc``)."""

    name = "bc"


class BCPPOController(LearnedController):
    """Behaviour cloning, then PPO fine-tuning (``python -m train bc-ppo``)."""

    name = "bc-ppo"


def residual_observation(observation: np.ndarray, expert_action: float) -> np.ndarray:
    """The residual policy's input: the env observation with the expert's action appended, shape (n + 1,)."""
    return np.concatenate([np.asarray(observation, dtype=np.float32).reshape(-1),
                           np.array([expert_action], dtype=np.float32)])


def residual_action(expert_action: float, policy_action: float, scale: float) -> float:
    """``clip(expert + scale * clip(policy, -1, 1), -1, 1)``: the expert's action plus a bounded correction."""
    p = 1.0 if policy_action > 1.0 else (-1.0 if policy_action < -1.0 else policy_action)
    a = expert_action + scale * p
    return 1.0 if a > 1.0 else (-1.0 if a < -1.0 else a)


def residual_gate(observation: np.ndarray, curvature_idx: np.ndarray, gate: Optional[float]) -> float:
    """The fraction of the residual's bound open on this cycle, in [0, 1]: ``min(1, dk / gate)``, with
    ``dk = max_j |k_j - k_0|`` the largest change of the path curvature (in units of the car's
    tightest, kmax, as the observation holds it) between the projection (k_0) and the pose after the
    delay and the previews. ``observation``: the env's, shape (n,) (or the residual's (n + 1,));
    ``curvature_idx``: the indices of its curvature entries, projection first
    (:func:`envs.lane_following.curvature_indices`, shape (2 + n_preview,)).

    Closed (0) where the road ahead keeps its curvature, a straight or a steady arc, which the expert
    tracks to a fraction of a millimetre; fully open where the curvature changes by ``gate`` kmax or
    more within the preview, where the delay makes the expert lag. ``gate`` None: always open (1), the
    constant bound of models trained before the gate existed.
    """
    if gate is None:
        return 1.0
    k = np.asarray(observation, dtype=np.float64).reshape(-1)[curvature_idx]
    change = float(np.max(np.abs(k[1:] - k[0])))
    return min(1.0, change / gate)


def check_seed(seed: Any, what: str = "seed") -> int:
    """``seed`` if it is a training seed, an integer in [0, 2**32 - 1] (not a bool or a float), else
    ``ValueError`` naming ``what``."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2 ** 32:
        raise ValueError(f"{what} must be an integer in [0, 2**32 - 1] (a training seed), got {seed!r}")
    return int(seed)


#: The bounds of ``residual_scale``, the correction's largest size (a fraction of full steering).
RESIDUAL_SCALE_RANGE = (1e-3, 1.0)


def check_residual_scale(scale: Any) -> float:
    """``scale`` as a float in :data:`RESIDUAL_SCALE_RANGE`; ``ValueError`` naming it otherwise (NaN, a string, absent)."""
    lo, hi = RESIDUAL_SCALE_RANGE
    if isinstance(scale, bool) or not isinstance(scale, numbers.Real) or not (lo <= scale <= hi):
        raise ValueError(f"residual_scale must be a number in [{lo:g}, {hi:g}] (a fraction of full steering), "
                         f"got {scale!r}")
    return float(scale)


#: The bounds of ``residual_gate`` (kmax): below, the gate is a switch; above, it opens only in the tightest turns.
RESIDUAL_GATE_RANGE = (1e-3, 2.0)


def check_residual_gate(gate: Any) -> Optional[float]:
    """``gate`` as a float in :data:`RESIDUAL_GATE_RANGE`, or None; ``ValueError`` naming it otherwise."""
    if gate is None:
        return None
    lo, hi = RESIDUAL_GATE_RANGE
    if isinstance(gate, bool) or not isinstance(gate, numbers.Real) or not (lo <= gate <= hi):  # NaN fails too
        raise ValueError(f"residual_gate must be a number in [{lo:g}, {hi:g}] (a curvature change in units of the "
                         f"car's tightest) or absent, got {gate!r}")
    return float(gate)


#: The longest decision period a residual may hold its correction over (s).
MAX_RESIDUAL_PERIOD_S = 1.0


def hold_cycles(period_s: Optional[float], dt: float) -> int:
    """Control cycles of ``dt`` seconds a residual correction decided every ``period_s`` is held for:
    ``max(1, round(period_s / dt))`` (1, a new correction every cycle, when ``period_s`` is None).

    Raises:
        ValueError: ``period_s`` outside (0, :data:`MAX_RESIDUAL_PERIOD_S`] or not finite, or ``dt`` not positive.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"the control period dt must be a positive number of seconds, got {dt!r}")
    if period_s is None:
        return 1
    if not (isinstance(period_s, (int, float)) and math.isfinite(period_s) and 0 < period_s <= MAX_RESIDUAL_PERIOD_S):
        raise ValueError(f"residual_period_s must be in (0, {MAX_RESIDUAL_PERIOD_S:g}] s, got {period_s!r}")
    return max(1, int(round(period_s / dt)))


class ResidualPPOController(LearnedController):
    """The clothoid expert plus a learned correction of at most ``residual_scale`` (action units).

    The policy reads the env observation and the expert's action (:func:`residual_observation`); its
    output, clipped to [-1, 1] and times ``residual_scale`` (from the sidecar), is added to the
    expert's action (:func:`residual_action`). A zero policy is exactly the expert.

    The expert acts every control cycle. The policy decides its correction every
    ``residual_period_s`` seconds (sidecar; :func:`hold_cycles` cycles of the env's ``1 /
    policy_frequency``) and holds it in between, as in training (``train.ppo.make_residual_env``).
    A model without ``residual_period_s`` decides every cycle. With a ``residual_gate`` (sidecar),
    the bound is ``residual_scale`` times :func:`residual_gate` of each cycle's observation: no
    correction where the road ahead keeps its curvature.
    """

    name = "residual-ppo"
    EXTRA_INPUTS = 1  # the expert's action (residual_observation)

    def _init(self, state, meta) -> None:
        super()._init(state, meta)
        from agents.clothoid_tracking import ClothoidTrackingController

        self.residual_scale = check_residual_scale(meta.get("residual_scale"))
        period = meta.get("residual_period_s")
        self.residual_period_s = None if period is None else float(period)
        hold_cycles(self.residual_period_s, 0.01)  # a bad sidecar value fails on load
        self.residual_gate = check_residual_gate(meta.get("residual_gate"))
        if self.residual_gate is not None:
            from envs.lane_following import curvature_indices

            self._curvature_idx = curvature_indices(self.env_observation_shape[0])
        else:
            self._curvature_idx = None
        self.expert = ClothoidTrackingController(**meta.get("expert_params", {}))
        self._hold, self._cycle, self._correction = 1, 0, 0.0

    def reset(self, path, params, dt: float = 0.01, *, speed_profile=None) -> None:
        super().reset(path, params, dt, speed_profile=speed_profile)
        self.expert.reset(path, params, dt, speed_profile=speed_profile)
        self._hold, self._cycle, self._correction = hold_cycles(self.residual_period_s, dt), 0, 0.0

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        if observation is None:
            raise ValueError("the 'residual-ppo' controller reads the env's observation; got None")
        expert = float(self.params.steering_wheel_to_action(self.expert.act(state, observation))[0])
        if self._cycle % self._hold == 0:
            self._correction = self.policy_action(residual_observation(observation, expert))
        self._cycle += 1
        gate = residual_gate(observation, self._curvature_idx, self.residual_gate)
        a = residual_action(expert, self._correction, self.residual_scale * gate)
        command = self.params.action_to_steering_wheel([a])
        self.last_command = command
        return command


CONTROLLERS = {c.name: c for c in (PPOController, BCController, BCPPOController, ResidualPPOController)}


def to_sb3(weights: PathLike, env=None, sidecar: Optional[PathLike] = None):
    """A stable-baselines3 ``PPO`` with the model's weights (actor, critic and log-std), for
    fine-tuning, ``model.save(...)`` (an SB3 ``.zip`` for ``PPO.load`` / ``rl_zoo3.enjoy``) or
    ``evaluate_policy``. ``env`` (optional) is the env it will be used with; its observation must
    have the model's shape. Loaded weights-only (:func:`load_model`)."""
    import torch
    from gymnasium import spaces
    from stable_baselines3 import PPO

    state, meta = load_model(weights, sidecar)
    shape = tuple(meta["observation_shape"])
    if meta.get("observation_mirror") is not None:
        raise ValueError(f"{str(weights)!r} is a mirror-odd policy (observation_mirror in its sidecar); an SB3 "
                         f"MlpPolicy would not compute it")
    if env is None:
        from stable_baselines3.common.env_util import make_vec_env  # a stand-in env with the right spaces
        import gymnasium as gym

        class _Spaces(gym.Env):
            observation_space = spaces.Box(-10.0, 10.0, shape, dtype=np.float32)
            action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

            def reset(self, *, seed=None, options=None):
                return np.zeros(shape, np.float32), {}

            def step(self, action):
                return np.zeros(shape, np.float32), 0.0, True, False, {}

        env = make_vec_env(_Spaces, n_envs=1)
    elif tuple(env.observation_space.shape) != shape:
        raise ValueError(f"the model reads observations of shape {shape}, the env gives "
                         f"{tuple(env.observation_space.shape)}")
    arch = list(meta["net_arch"])
    act_fn = torch.nn.Tanh if meta.get("activation", "tanh") == "tanh" else torch.nn.ReLU
    model = PPO("MlpPolicy", env, policy_kwargs=dict(net_arch=dict(pi=arch, vf=list(meta.get("vf_arch", arch))),
                                                     activation_fn=act_fn), device="cpu", verbose=0,
                **meta.get("ppo_kwargs", {}))
    model.policy.load_state_dict({k: torch.as_tensor(v, dtype=torch.float32) for k, v in state.items()})
    return model


def load_sb3_zip(path: PathLike, trust: bool = False):
    """An SB3 ``PPO`` from a ``.zip`` (a pickle: it can run code) only when ``trust=True``.

    Raises:
        ValueError: ``trust`` is False (the message says why), or the file does not load.
    """
    if not trust:
        raise ValueError(f"refusing to load {str(path)!r}: an SB3 .zip is unpickled with cloudpickle, which can run "
                         f"arbitrary code; pass trust=True only for a file you trust, or use the "
                         f"weights-only .pt models of `python -m train`")
    from stable_baselines3 import PPO
    try:
        return PPO.load(str(path), device="cpu")
    except Exception as exc:
        raise ValueError(f"cannot load the SB3 model {str(path)!r}: {type(exc).__name__}: {exc}") from None


class SB3ZipController(LearnedController):
    """A foreign SB3 PPO ``.zip`` as a controller (``make_controller("sb3", model_path=..., trust=True)``)."""

    name = "sb3"
    SOURCE = "the zip's observation space"

    def __init__(self, model_path: PathLike, trust: bool = False) -> None:
        Controller.__init__(self)
        model = load_sb3_zip(model_path, trust=trust)
        arch = model.policy.net_arch
        pi = list(arch["pi"]) if isinstance(arch, dict) else list(arch)
        act = "relu" if "ReLU" in type(model.policy.activation_fn()).__name__ else "tanh"
        shape = list(model.observation_space.shape)
        if len(shape) != 1:
            raise ValueError(f"{os.fspath(model_path)!r}: the zip's observation space must be 1-D, got shape "
                             f"{tuple(shape)}")
        self._init({k: v.detach().double().cpu().numpy() for k, v in model.policy.state_dict().items()},
                   {"agent": "sb3", "net_arch": pi, "activation": act, "observation_shape": shape})
        self.model_path = Path(model_path)

    @classmethod
    def ready(cls) -> bool:
        return False  # needs a model path and the trust opt-in
