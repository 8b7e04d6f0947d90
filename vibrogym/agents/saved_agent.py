"""Saved agents: a directory with the trained model and everything needed to replay it.

Layout of an agent directory (written by :func:`save_agent`, read by :meth:`SavedAgent.load`)::

    agent.json          format marker and version, algo, env id and version, env kwargs,
                        policy, seed, training steps, spaces, package versions, metrics
    model.zip           the stable-baselines3 model (``model.save``)
    vecnormalize.npz    observation/return normalisation statistics (only if normalised):
                        plain arrays, loaded without unpickling
    config.yml          the hyper-parameters it was trained with (an rl-zoo3-style block)

.. warning::
   ``model.zip`` is an SB3 archive whose entries are *unpickled* on load (cloudpickle),
   which can run arbitrary code. Load only agents you trust (your own, or from this
   repository). :meth:`SavedAgent.load` reads only the JSON metadata; the model is unpickled
   when :meth:`SavedAgent.load_model` or :meth:`SavedAgent.controller` is called.

:class:`AgentController` plays a saved (or in-training) model through the common
controller protocol (:mod:`vibrogym.baselines.base`): deterministic actions, with the saved
observation normalisation applied, recurrent state kept within an episode.
"""

from __future__ import annotations

import dataclasses
import json
import platform
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import vibrogym
from vibrogym.agents.hyperparams import ALGOS, AgentConfig
from vibrogym.baselines.base import BaseController
from vibrogym.errors import ParameterError, ShapeError

FORMAT = "vibrogym-agent"
FORMAT_VERSION = 1
META_FILE, MODEL_FILE, NORM_FILE, CONFIG_FILE = ("agent.json", "model.zip", "vecnormalize.npz",
                                                 "config.yml")
_REQUIRED_META = {"format", "format_version", "algo", "env_id", "env_version", "env_kwargs",
                  "observation_shape", "action_shape", "num_timesteps", "seed", "metrics"}


class AgentFormatError(ParameterError):
    """A path is not a vibrogym agent directory (or one of an unsupported format version)."""


@dataclasses.dataclass(frozen=True)
class ObsNormalization:
    """``VecNormalize`` statistics: ``obs' = clip((obs - mean) / sqrt(var + eps), +-clip_obs)``."""

    norm_obs: bool
    norm_reward: bool
    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float
    ret_mean: np.ndarray
    ret_var: np.ndarray
    ret_count: float
    clip_obs: float
    clip_reward: float
    epsilon: float
    gamma: float

    def apply(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return obs.astype(np.float32)
        out = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(out, -self.clip_obs, self.clip_obs).astype(np.float32)

    @classmethod
    def from_vec_normalize(cls, vn) -> ObsNormalization:
        return cls(bool(vn.norm_obs), bool(vn.norm_reward), np.array(vn.obs_rms.mean, float),
                   np.array(vn.obs_rms.var, float), float(vn.obs_rms.count),
                   np.array(vn.ret_rms.mean, float), np.array(vn.ret_rms.var, float),
                   float(vn.ret_rms.count), float(vn.clip_obs), float(vn.clip_reward),
                   float(vn.epsilon), float(vn.gamma))

    def to_vec_normalize(self, venv, training: bool = True):
        """A ``VecNormalize`` over ``venv`` carrying these statistics (resume/fine-tune)."""
        from stable_baselines3.common.vec_env import VecNormalize

        vn = VecNormalize(venv, training=training, norm_obs=self.norm_obs,
                          norm_reward=self.norm_reward, clip_obs=self.clip_obs,
                          clip_reward=self.clip_reward, gamma=self.gamma, epsilon=self.epsilon)
        vn.obs_rms.mean, vn.obs_rms.var, vn.obs_rms.count = (self.obs_mean.copy(),
                                                             self.obs_var.copy(), self.obs_count)
        vn.ret_rms.mean, vn.ret_rms.var, vn.ret_rms.count = (self.ret_mean.copy(),
                                                             self.ret_var.copy(), self.ret_count)
        return vn

    def save(self, path: Path) -> None:
        np.savez(path, **{f.name: np.asarray(getattr(self, f.name))
                          for f in dataclasses.fields(self)})

    @classmethod
    def load(cls, path: Path) -> ObsNormalization:
        with np.load(path, allow_pickle=False) as z:
            missing = {f.name for f in dataclasses.fields(cls)} - set(z.files)
            if missing:
                raise AgentFormatError(f"{path} lacks normalisation entries {sorted(missing)}")
            kw = {}
            for f in dataclasses.fields(cls):
                v = z[f.name]
                kw[f.name] = (bool(v) if f.type in ("bool", bool) else
                              float(v) if f.type in ("float", float) else v.astype(float))
        return cls(**kw)


class AgentController(BaseController):
    """A trained SB3 policy as a controller: deterministic, normalisation applied.

    Parameters
    ----------
    model : an SB3 / sb3-contrib model (``PPO``, ``SAC``, ``TD3``, ``RecurrentPPO``).
    normalization : the observation normalisation it was trained with (None: none).
    name : leaderboard name.
    legacy_scale : for agents trained before the envs scaled their observations
        (:mod:`vibrogym.envs.observation`): the env's ``observation_scale``, by which each
        observation is multiplied back to the physical units the agent saw (None: none).

    ``act`` takes one observation (the env's single shape) or a batch ``(n, *shape)``
    (``supports_batch = True``) and returns actions in [-1, 1] (float64). A recurrent
    policy's LSTM state is carried between calls and cleared by ``reset``.
    """

    supports_batch = True

    def __init__(self, model, normalization: ObsNormalization | None = None, name: str = "agent",
                 legacy_scale=None):
        super().__init__(model.action_space.shape)
        self.model = model
        self.normalization = normalization
        self.legacy_scale = None if legacy_scale is None else np.asarray(legacy_scale, float)
        self.name = name
        self.obs_shape = tuple(model.observation_space.shape)
        self.recurrent = hasattr(model.policy, "lstm_actor")
        self._state = None

    def reset(self, seed: int | None = None) -> None:
        self._state = None

    def act(self, observation):
        obs = np.asarray(observation, dtype=np.float64)
        batched = obs.shape[1:] == self.obs_shape
        if not batched and obs.shape != self.obs_shape:
            raise ShapeError(f"observation has shape {obs.shape}, expected {self.obs_shape} "
                             f"or (n, *{self.obs_shape})")
        x = obs if batched else obs[None]
        if self.legacy_scale is not None:
            x = (x * self.legacy_scale).astype(np.float32)  # what the env observed then
        if self.normalization is not None:
            x = self.normalization.apply(x)
        x = x.astype(np.float32)
        if self.recurrent:
            start = np.full(len(x), self._state is None, dtype=bool)
            action, self._state = self.model.predict(x, state=self._state, episode_start=start,
                                                     deterministic=True)
        else:
            action, _ = self.model.predict(x, deterministic=True)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return action if batched else action[0]


def _env_version(env_id: str) -> int | None:
    import gymnasium as gym

    return gym.spec(env_id).version


def _versions() -> dict[str, str]:
    out = {"vibrogym": vibrogym.__version__, "python": platform.python_version()}
    for mod in ("stable_baselines3", "sb3_contrib", "torch", "gymnasium", "numpy"):
        try:
            out[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return out


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


@dataclasses.dataclass(frozen=True)
class SavedAgent:
    """A validated agent directory (see the module docstring). Create with :meth:`load`."""

    path: Path
    algo: str
    env_id: str
    env_version: int | None
    env_kwargs: dict[str, Any]
    num_timesteps: int
    seed: int | None
    metrics: dict[str, Any]
    config: dict[str, Any]
    metadata: dict[str, Any]

    @classmethod
    def load(cls, path: str | Path) -> SavedAgent:
        """Read and check an agent directory's metadata (no code is unpickled here).

        Raises :class:`AgentFormatError` for anything that is not such a directory
        (a file, a bare ``.zip``, a missing or malformed ``agent.json``, a missing model).
        """
        p = Path(path)
        what = f"{str(p)!r} is not a vibrogym agent directory"
        if not p.exists():
            raise AgentFormatError(f"{what}: it does not exist")
        if not p.is_dir():
            hint = (" (a bare SB3 .zip; an agent directory holds model.zip with agent.json, "
                    "written by `vibrogym train`)" if p.suffix == ".zip" else "")
            raise AgentFormatError(f"{what}: it is a file{hint}")
        meta_path = p / META_FILE
        if not meta_path.is_file():
            raise AgentFormatError(f"{what}: {META_FILE} is missing")
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise AgentFormatError(f"{what}: {META_FILE} is not valid JSON ({exc})") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise AgentFormatError(f"{what}: {META_FILE} has no \"format\": \"{FORMAT}\" marker")
        if meta.get("format_version") != FORMAT_VERSION:
            raise AgentFormatError(f"{str(p)!r}: agent format version {meta.get('format_version')!r} "
                                   f"is not supported (this vibrogym reads {FORMAT_VERSION})")
        missing = _REQUIRED_META - set(meta)
        if missing:
            raise AgentFormatError(f"{what}: {META_FILE} lacks {sorted(missing)}")
        if meta["algo"] not in ALGOS:
            raise AgentFormatError(f"{str(p)!r}: algo {meta['algo']!r} is not one of {list(ALGOS)}")
        if not (p / MODEL_FILE).is_file():
            raise AgentFormatError(f"{what}: {MODEL_FILE} is missing")
        if meta.get("normalize") and not (p / NORM_FILE).is_file():
            raise AgentFormatError(f"{what}: it was trained with normalisation but {NORM_FILE} is missing")
        config = {}
        if (p / CONFIG_FILE).is_file():
            try:
                config = yaml.safe_load((p / CONFIG_FILE).read_text(encoding="utf-8")) or {}
            except (yaml.YAMLError, UnicodeDecodeError) as exc:
                first = str(exc).splitlines()[0]
                raise AgentFormatError(f"{what}: {CONFIG_FILE} is not valid YAML ({first})") from None
            if not isinstance(config, dict):
                raise AgentFormatError(f"{what}: {CONFIG_FILE} is not a mapping")
        return cls(p, meta["algo"], meta["env_id"], meta["env_version"], dict(meta["env_kwargs"]),
                   int(meta["num_timesteps"]), meta["seed"], dict(meta["metrics"]), config, meta)

    @property
    def name(self) -> str:
        """Leaderboard name: ``agent.json``'s ``name``, else the directory name."""
        return self.metadata.get("name") or self.path.name

    def normalization(self) -> ObsNormalization | None:
        f = self.path / NORM_FILE
        return ObsNormalization.load(f) if f.is_file() else None

    def load_model(self, env=None, device: str = "cpu"):
        """Unpickle and return the SB3 model (trusted agents only, see the module warning)."""
        from vibrogym.agents.train import algo_class

        try:
            model = algo_class(self.algo).load(self.path / MODEL_FILE, env=env, device=device)
        except Exception as exc:  # noqa: BLE001  (any failure to read the file is the file's)
            raise AgentFormatError(
                f"{str(self.path)!r}: {MODEL_FILE} cannot be loaded as a {self.algo} model "
                f"(agent.json's algo) - truncated, or saved by another algorithm? "
                f"({type(exc).__name__}: {exc})") from exc
        obs_shape, act_shape = tuple(self.metadata["observation_shape"]), tuple(self.metadata["action_shape"])
        if model.observation_space.shape != obs_shape or model.action_space.shape != act_shape:
            raise AgentFormatError(f"{str(self.path)!r}: model spaces {model.observation_space.shape}/"
                                   f"{model.action_space.shape} differ from agent.json {obs_shape}/{act_shape}")
        return model

    def make_env(self, **overrides):
        """``gymnasium.make(env_id, **env_kwargs)`` with the agent's env arguments."""
        import gymnasium as gym

        return gym.make(self.env_id, **{**self.env_kwargs, **overrides})

    @property
    def observation_scaled(self) -> bool:
        """Whether it was trained on the scaled observations of :mod:`vibrogym.envs.observation`
        (``agent.json``'s ``observation_scaled``; agents saved before have none)."""
        return bool(self.metadata.get("observation_scaled", False))

    def controller(self, env=None) -> AgentController:
        """The agent as a controller; checks the spaces against ``env`` when given.

        An agent trained before the observations were scaled gets them multiplied back by the
        env's ``observation_scale`` (:class:`AgentController`'s ``legacy_scale``)."""
        model = self.load_model()
        legacy = None
        if not self.observation_scaled:
            scale_env = env if env is not None else self.make_env()
            legacy = getattr(scale_env.unwrapped, "observation_scale", None)
            if scale_env is not env:
                scale_env.close()
        if env is not None:
            obs, act = env.observation_space, env.action_space
            if hasattr(env, "single_observation_space"):
                obs, act = env.single_observation_space, env.single_action_space
            if obs.shape != model.observation_space.shape or act.shape != model.action_space.shape:
                raise ShapeError(f"agent {str(self.path)!r} expects observations {model.observation_space.shape} "
                                 f"and actions {model.action_space.shape}, the env has {obs.shape} and "
                                 f"{act.shape} (was it trained with env_kwargs {self.env_kwargs}?)")
        return AgentController(model, self.normalization(), name=self.name, legacy_scale=legacy)


def is_agent_dir(path) -> bool:
    """Whether ``path`` looks like an agent directory (has an ``agent.json``); cheap check."""
    p = Path(path)
    return p.is_dir() and (p / META_FILE).is_file()


def save_agent(path: str | Path, model, config: AgentConfig, *, vec_normalize=None,
               seed: int | None = None, metrics: dict | None = None,
               evaluation: dict | None = None, name: str | None = None) -> SavedAgent:
    """Write an agent directory at ``path`` (created; existing agent files overwritten)."""
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    model.save(p / MODEL_FILE)
    norm = None
    if vec_normalize is not None:
        norm = ObsNormalization.from_vec_normalize(vec_normalize)
        norm.save(p / NORM_FILE)
    elif (p / NORM_FILE).exists():
        (p / NORM_FILE).unlink()
    (p / CONFIG_FILE).write_text(yaml.safe_dump({config.env_id: config.to_dict()}, sort_keys=False),
                                 encoding="utf-8")
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "name": name,
            "algo": config.algo, "policy": config.policy, "env_id": config.env_id,
            "env_version": _env_version(config.env_id), "env_kwargs": config.env_kwargs,
            "normalize": norm is not None, "observation_scaled": True,
            "num_timesteps": int(model.num_timesteps),
            "seed": seed, "observation_shape": list(model.observation_space.shape),
            "action_shape": list(model.action_space.shape), "versions": _versions(),
            "evaluation": evaluation or {}, "metrics": metrics or {}}
    (p / META_FILE).write_text(json.dumps(_jsonable(meta), indent=2) + "\n", encoding="utf-8")
    return SavedAgent.load(p)
