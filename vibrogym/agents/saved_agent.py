"""Saved agents: a directory with the trained policy and everything needed to replay it.

Layout of an agent directory (written by :func:`save_agent`, read by :meth:`SavedAgent.load`),
format version 2::

    agent.json          format marker and version, algo, env id and version, env kwargs,
                        policy name and ``policy_spec`` (class name and constructor
                        arguments as plain JSON), seed, training steps, spaces, package
                        versions, metrics
    policy.safetensors  the policy's weights: tensors only (safetensors)
    vecnormalize.npz    observation/return normalisation statistics (only if normalised):
                        plain arrays, loaded without unpickling
    config.yml          the hyper-parameters it was trained with (an rl-zoo3-style block)

Loading never unpickles anything by default: the architecture is rebuilt by name from
``agent.json`` and the weights are read as tensors (:mod:`vibrogym.agents.safe_policy`).

Legacy agents (format version 1) hold an SB3 ``model.zip`` instead of the weights, whose
entries are *unpickled* on load (cloudpickle): that runs whatever code the file's author
put there. They load only with an explicit opt-in, ``trust=True`` here
(``--trust-agent`` on ``vibrogym evaluate``/``bench``); otherwise
:class:`UntrustedAgentError` says why. :func:`convert_agent` turns a trusted legacy agent
into the safe format once.

:class:`AgentController` plays a saved (or in-training) policy through the common
controller protocol (:mod:`vibrogym.baselines.base`): deterministic actions, with the saved
observation normalisation applied, recurrent state kept within an episode.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import vibrogym
from vibrogym.agents.hyperparams import ALGOS, ALL_ALGOS, AgentConfig  # noqa: F401 (ALGOS)
from vibrogym.baselines.base import BaseController
from vibrogym.errors import ParameterError, ShapeError
from vibrogym.machine import describe

FORMAT = "vibrogym-agent"
#: 2: weights as safetensors + ``policy_spec`` (safe); 1: a pickled SB3 ``model.zip``.
FORMAT_VERSION = 2
LEGACY_FORMAT_VERSION = 1
META_FILE, WEIGHTS_FILE, NORM_FILE, CONFIG_FILE = (
    "agent.json",
    "policy.safetensors",
    "vecnormalize.npz",
    "config.yml",
)
#: Largest ``agent.json`` read (bytes); the reference agents' are ~3 kB.
MAX_META_BYTES = 1 << 20
#: Largest file read from an agent directory (bytes): weights, a legacy zip, curves; the
#: reference agents' largest is ~60 kB, a 5-million-parameter float32 policy 20 MB.
MAX_AGENT_FILE_BYTES = 64 << 20
#: The legacy pickled SB3 archive (format 1; still accepted with ``trust=True``).
MODEL_FILE = "model.zip"
_REQUIRED_META = {
    "format",
    "format_version",
    "algo",
    "env_id",
    "env_version",
    "env_kwargs",
    "observation_shape",
    "action_shape",
    "num_timesteps",
    "seed",
    "metrics",
}


class AgentFormatError(ParameterError):
    """A path is not a vibrogym agent directory (or one of an unsupported format version)."""


def _check_meta_types(path: Path, meta: dict) -> None:
    """Refuse ``agent.json`` fields of the wrong type with one :class:`AgentFormatError`
    line (a string or NaN step count, an env id that would import a module ...)."""
    from vibrogym.envs.catalog import check_env_id

    where = f"{str(path)!r}: {META_FILE}"
    steps = meta["num_timesteps"]
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise AgentFormatError(f"{where}: num_timesteps = {steps!r} is not a whole number >= 0")
    seed = meta["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise AgentFormatError(f"{where}: seed = {seed!r} is not an integer or null")
    for key in ("env_kwargs", "metrics"):
        if not isinstance(meta[key], dict):
            raise AgentFormatError(f"{where}: {key} is not a mapping")
    for key in ("observation_shape", "action_shape"):
        shape = meta[key]
        if (
            not isinstance(shape, list)
            or len(shape) > 4
            or not all(
                isinstance(n, int) and not isinstance(n, bool) and 0 < n <= 4096 for n in shape
            )
        ):
            raise AgentFormatError(
                f"{where}: {key} = {shape!r} is not a list of at most 4 sizes in [1, 4096]"
            )
    try:
        check_env_id(meta["env_id"], field=f"{where}: env_id")
    except ParameterError as exc:
        raise AgentFormatError(str(exc)) from None


class UntrustedAgentError(AgentFormatError):
    """A legacy (pickled) agent was to be loaded without the explicit trust opt-in."""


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
        return cls(
            bool(vn.norm_obs),
            bool(vn.norm_reward),
            np.array(vn.obs_rms.mean, float),
            np.array(vn.obs_rms.var, float),
            float(vn.obs_rms.count),
            np.array(vn.ret_rms.mean, float),
            np.array(vn.ret_rms.var, float),
            float(vn.ret_rms.count),
            float(vn.clip_obs),
            float(vn.clip_reward),
            float(vn.epsilon),
            float(vn.gamma),
        )

    def to_vec_normalize(self, venv, training: bool = True):
        """A ``VecNormalize`` over ``venv`` carrying these statistics (resume/fine-tune)."""
        from stable_baselines3.common.running_mean_std import RunningMeanStd
        from stable_baselines3.common.vec_env import VecNormalize

        vn = VecNormalize(
            venv,
            training=training,
            norm_obs=self.norm_obs,
            norm_reward=self.norm_reward,
            clip_obs=self.clip_obs,
            clip_reward=self.clip_reward,
            gamma=self.gamma,
            epsilon=self.epsilon,
        )
        if not isinstance(vn.obs_rms, RunningMeanStd):  # one per key of a Dict space
            raise ParameterError(
                f"the observation space {venv.observation_space} is a Dict: "
                "these statistics are of one observation vector"
            )
        vn.obs_rms.mean, vn.obs_rms.var, vn.obs_rms.count = (
            self.obs_mean.copy(),
            self.obs_var.copy(),
            self.obs_count,
        )
        vn.ret_rms.mean, vn.ret_rms.var, vn.ret_rms.count = (
            self.ret_mean.copy(),
            self.ret_var.copy(),
            self.ret_count,
        )
        return vn

    def save(self, path: Path) -> None:
        arrays = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        # mypy matches **arrays against allow_pickle: bool too (no field is so named)
        np.savez(path, **arrays)  # type: ignore[arg-type]  # (see above)

    @classmethod
    def load(cls, path: Path) -> ObsNormalization:
        """Read the statistics of a ``vecnormalize.npz`` (never unpickled; a file that is
        not such an archive is an :class:`AgentFormatError`)."""
        from vibrogym.untrusted import regular_file

        regular_file(
            path, max_bytes=MAX_AGENT_FILE_BYTES, root=Path(path).parent, what="normalisation file"
        )
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = {f.name for f in dataclasses.fields(cls)} - set(z.files)
                if missing:
                    raise AgentFormatError(f"{path} lacks normalisation entries {sorted(missing)}")
                kw: dict[str, Any] = {}
                for f in dataclasses.fields(cls):
                    v = z[f.name]
                    kw[f.name] = (
                        bool(v)
                        if f.type in ("bool", bool)
                        else float(v)
                        if f.type in ("float", float)
                        else v.astype(float)
                    )
        except (ValueError, TypeError, OSError, EOFError, zipfile.BadZipFile) as exc:
            raise AgentFormatError(
                f"{str(path)!r} is not a readable normalisation archive "
                f"({type(exc).__name__}: {str(exc)[:120]})"
            ) from None
        if kw["obs_mean"].shape != kw["obs_var"].shape or kw["obs_mean"].ndim > 2:
            raise AgentFormatError(
                f"{str(path)!r}: obs_mean {kw['obs_mean'].shape} and "
                f"obs_var {kw['obs_var'].shape} are not one vector shape"
            )
        return cls(**kw)


class AgentController(BaseController):
    """A trained policy as a controller: deterministic, normalisation applied.

    Parameters
    ----------
    model : an SB3 / sb3-contrib model (``PPO``, ``SAC``, ``TD3``, ``RecurrentPPO``) or its
        policy (what :meth:`SavedAgent.load_policy` rebuilds), or an APG policy
        (:mod:`vibrogym.agents.apg`); all ``predict`` alike. A policy whose
        ``is_recurrent`` is true (APG with past actions fed back) or that has an LSTM
        keeps its state between calls.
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
    batch_exact = False  # float32 networks: a block forward rounds rows differently

    def __init__(
        self,
        model,
        normalization: ObsNormalization | None = None,
        name: str = "agent",
        legacy_scale=None,
    ):
        super().__init__(model.action_space.shape)
        self.model = model
        self.normalization = normalization
        self.legacy_scale = None if legacy_scale is None else np.asarray(legacy_scale, float)
        self.name = name
        self.obs_shape = tuple(model.observation_space.shape)
        policy = getattr(model, "policy", model)  # SB3's LSTM, or an apg policy's action history
        self.recurrent = bool(getattr(policy, "is_recurrent", hasattr(policy, "lstm_actor")))
        # the policy's recurrent state: the LSTM's (h, c) tensors, or what an APG policy's
        # predict returns (None: start afresh)
        self._state: Any = None
        self._torch_device = None
        self._head = None  # deterministic_head(policy), built on the first call

    def reset(self, seed: int | None = None) -> None:
        self._state = None

    def __getstate__(self):
        """Copies and pickles leave out the cached head and device: the head is a closure
        over *this* controller's policy (``deepcopy`` would share it with the original), so a
        copy builds its own on its first call."""
        state = dict(self.__dict__)
        state["_head"] = state["_torch_device"] = None
        return state

    def act(self, observation):
        obs = np.asarray(observation, dtype=np.float64)
        batched = obs.shape[1:] == self.obs_shape
        if not batched and obs.shape != self.obs_shape:
            raise ShapeError(
                f"observation has shape {obs.shape}, expected {self.obs_shape} "
                f"or (n, *{self.obs_shape})"
            )
        x = obs if batched else obs[None]
        if self.legacy_scale is not None:
            x = (x * self.legacy_scale).astype(np.float32)  # what the env observed then
        if self.normalization is not None:
            x = self.normalization.apply(x)
        x = x.astype(np.float32)
        policy = getattr(self.model, "policy", self.model)
        if hasattr(policy, "lstm_actor"):
            action = self._predict_lstm(policy, x)
        elif self.recurrent or not hasattr(policy, "_predict"):  # (an APG policy: its predict)
            start = np.full(len(x), self._state is None, dtype=bool)
            action, self._state = self.model.predict(
                x, state=self._state, episode_start=start, deterministic=True
            )
        else:
            action = self._predict(policy, x)
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return action if batched else action[0]

    def _device(self, policy):
        """The policy's device, read once (SB3's ``device`` property walks the parameters
        on every read)."""
        if self._torch_device is None:
            self._torch_device = policy.device
        return self._torch_device

    def _ready_head(self, policy):
        """The policy in eval mode (SB3's ``set_training_mode(False)``, only when it is in
        training mode: walking the module tree on every step took a third of an agent job)
        and its :func:`deterministic_head`, built on the first call."""
        if policy.training:
            policy.set_training_mode(False)
        if self._head is None:
            self._head = deterministic_head(policy)
        return self._head

    def _predict(self, policy, x: np.ndarray) -> np.ndarray:
        """``policy.predict(x, deterministic=True)`` without its per-call input checks: the
        same tensor operations (:func:`deterministic_head`, then SB3's unscaling of a
        squashed output or its clip to the action space), so the same actions bit for bit
        (``tests/test_agents.py`` holds them equal), 2-4x faster for these small networks."""
        import torch

        head = self._ready_head(policy)
        with torch.no_grad():
            out = head(torch.as_tensor(x, device=self._device(policy)))
        return self._to_action_space(policy, out)

    def _predict_lstm(self, policy, x: np.ndarray) -> np.ndarray:
        """sb3-contrib's ``RecurrentActorCriticPolicy.predict(x, state, episode_start,
        deterministic=True)`` with the LSTM state kept as float32 tensors between calls (SB3
        round-trips it through numpy every step, losslessly) and the mean action read
        without building the distribution (:func:`deterministic_head`): the same tensor
        operations, so the same actions and states bit for bit. Zero states and
        ``episode_start`` true on the first call after :meth:`reset`, as SB3 starts them."""
        import torch

        head = self._ready_head(policy)
        with torch.no_grad():
            device = self._device(policy)
            obs = torch.as_tensor(x, device=device)
            start = self._state is None
            if start:
                zeros = torch.zeros(
                    (policy.lstm_hidden_state_shape[0], len(x), policy.lstm_hidden_state_shape[2]),
                    device=device,
                )
                self._state = (zeros, zeros)
            starts = torch.full((len(x),), float(start), device=device)
            out, self._state = head(obs, self._state, starts)
        return self._to_action_space(policy, out)

    @staticmethod
    def _to_action_space(policy, out) -> np.ndarray:
        """SB3's end of ``predict``: numpy, then unscaled (squashed output) or clipped."""
        out = out.cpu().numpy().reshape((-1, *policy.action_space.shape))
        if policy.squash_output:
            return policy.unscale_action(out)
        return np.clip(out, policy.action_space.low, policy.action_space.high)


def deterministic_head(policy):
    """The deterministic action of an SB3 policy as one chain of its own modules.

    SB3's ``_predict(obs, deterministic=True)`` builds a torch distribution per call and
    returns its mode; for the shipped policy types the mode is a plain function of the
    network's output, computed here by the same modules in the same order, so the result
    is the same tensor bit for bit:

    * ``ActorCriticPolicy`` (PPO) with a diagonal Gaussian, no SDE: the mode is the mean,
      ``action_net(mlp_extractor.forward_actor(features))``;
    * sb3-contrib's ``RecurrentActorCriticPolicy``: the same after the actor LSTM
      (``_process_sequence``), returning ``(action, lstm_states)``; call it as
      ``head(obs, lstm_states, episode_starts)``;
    * ``SACPolicy`` without SDE: the squashed Gaussian's mode ``tanh(mu(latent_pi(features)))``.

    Anything else (TD3, whose ``_predict`` is already its actor; APG; SDE; other
    distributions) gets ``policy._predict(obs, deterministic=True)``.
    """
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy, BaseModel
    from stable_baselines3.sac.policies import SACPolicy

    def features(module, extractor, obs):  # SB3's BaseModel.extract_features, not an override
        return BaseModel.extract_features(module, obs, extractor)

    if (
        isinstance(policy, ActorCriticPolicy)
        and not policy.use_sde
        and type(policy.action_dist) is DiagGaussianDistribution
    ):
        if hasattr(policy, "lstm_actor"):
            # sb3-contrib's RecurrentActorCriticPolicy (an optional dependency, not imported)
            lstm_policy: Any = policy

            def recurrent(obs, lstm_states, episode_starts):
                latent, lstm_states = lstm_policy._process_sequence(
                    features(lstm_policy, lstm_policy.pi_features_extractor, obs),
                    lstm_states,
                    episode_starts,
                    lstm_policy.lstm_actor,
                )
                return (
                    lstm_policy.action_net(lstm_policy.mlp_extractor.forward_actor(latent)),
                    lstm_states,
                )

            return recurrent
        return lambda obs: policy.action_net(
            policy.mlp_extractor.forward_actor(features(policy, policy.pi_features_extractor, obs))
        )
    if isinstance(policy, SACPolicy) and not policy.actor.use_sde:
        import torch

        actor = policy.actor
        return lambda obs: torch.tanh(
            actor.mu(actor.latent_pi(features(actor, actor.features_extractor, obs)))
        )
    if hasattr(policy, "lstm_actor"):
        return lambda obs, lstm_states, episode_starts: policy._predict(
            obs, lstm_states=lstm_states, episode_starts=episode_starts, deterministic=True
        )
    return lambda obs: policy._predict(obs, deterministic=True)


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
        """Read and check an agent directory's metadata (nothing is unpickled here).

        Raises :class:`AgentFormatError` for anything that is not such a directory
        (a file, a bare ``.zip``, a missing or malformed ``agent.json``, missing weights).
        """
        p = Path(path)
        what = f"{str(p)!r} is not a vibrogym agent directory"
        if not p.exists():
            raise AgentFormatError(f"{what}: it does not exist")
        if not p.is_dir():
            raise AgentFormatError(f"{what}: it is a file{conversion_hint(p)}")
        meta_path = p / META_FILE
        if not meta_path.exists():
            raise AgentFormatError(f"{what}: {META_FILE} is missing{conversion_hint(p)}")
        from vibrogym.untrusted import UntrustedFileError, read_json, regular_file

        try:
            meta = read_json(meta_path, max_bytes=MAX_META_BYTES, root=p, what=META_FILE)
        except UntrustedFileError as exc:
            raise AgentFormatError(f"{what}: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise AgentFormatError(f'{what}: {META_FILE} has no "format": "{FORMAT}" marker')
        version = meta.get("format_version")
        if version not in (FORMAT_VERSION, LEGACY_FORMAT_VERSION):
            raise AgentFormatError(
                f"{str(p)!r}: agent format version {version!r} is not "
                f"supported (this vibrogym reads {LEGACY_FORMAT_VERSION} "
                f"and {FORMAT_VERSION})"
            )
        missing = _REQUIRED_META - set(meta) | (
            {"policy", "policy_spec"} - set(meta) if version == FORMAT_VERSION else set()
        )
        if missing:
            raise AgentFormatError(f"{what}: {META_FILE} lacks {sorted(missing)}")
        if meta["algo"] not in ALL_ALGOS:
            raise AgentFormatError(
                f"{str(p)!r}: algo {meta['algo']!r} is not one of {list(ALL_ALGOS)}"
            )
        _check_meta_types(p, meta)
        needed = WEIGHTS_FILE if version == FORMAT_VERSION else MODEL_FILE
        if not (p / needed).exists():
            raise AgentFormatError(f"{what}: {needed} is missing")
        if meta.get("normalize") and not (p / NORM_FILE).exists():
            raise AgentFormatError(
                f"{what}: it was trained with normalisation but {NORM_FILE} is missing"
            )
        for name in (needed, NORM_FILE, CONFIG_FILE):
            if (p / name).exists() or (p / name).is_symlink():
                try:
                    regular_file(
                        p / name, max_bytes=MAX_AGENT_FILE_BYTES, root=p, what=f"agent file {name}"
                    )
                except UntrustedFileError as exc:
                    raise AgentFormatError(str(exc)) from None
        config: dict[str, Any] = {}
        if (p / CONFIG_FILE).is_file():  # size- and alias-capped: an agent is untrusted data
            from vibrogym.safe_yaml import YAMLInputError, load_yaml

            try:
                config = load_yaml(p / CONFIG_FILE) or {}
            except YAMLInputError as exc:
                raise AgentFormatError(f"{what}: {CONFIG_FILE}: {exc}") from None
        return cls(
            p,
            meta["algo"],
            meta["env_id"],
            meta["env_version"],
            dict(meta["env_kwargs"]),
            int(meta["num_timesteps"]),
            meta["seed"],
            dict(meta["metrics"]),
            config,
            meta,
        )

    @property
    def name(self) -> str:
        """Leaderboard name: ``agent.json``'s ``name``, else the directory name."""
        return self.metadata.get("name") or self.path.name

    @property
    def is_legacy(self) -> bool:
        """Whether this is a format-1 agent (a pickled ``model.zip``, trusted loading only)."""
        return self.metadata["format_version"] == LEGACY_FORMAT_VERSION

    def normalization(self) -> ObsNormalization | None:
        f = self.path / NORM_FILE
        return ObsNormalization.load(f) if f.is_file() else None

    def _check_spaces(self, obs_shape, act_shape) -> None:
        want = tuple(self.metadata["observation_shape"]), tuple(self.metadata["action_shape"])
        if (tuple(obs_shape), tuple(act_shape)) != want:
            raise AgentFormatError(
                f"{str(self.path)!r}: policy spaces {tuple(obs_shape)}/"
                f"{tuple(act_shape)} differ from agent.json {want[0]}/{want[1]}"
            )

    def load_policy(self, device: str = "cpu"):
        """The policy rebuilt from ``agent.json`` and ``policy.safetensors`` (no unpickling;
        :func:`vibrogym.agents.safe_policy.build_policy`). Format-2 agents only."""
        from vibrogym.agents.safe_policy import SpecError, build_policy

        if self.is_legacy:
            raise UntrustedAgentError(self.legacy_message())
        try:
            policy = build_policy(
                self.algo,
                self.metadata["policy"],
                self.metadata["policy_spec"],
                self.path / WEIGHTS_FILE,
                device=device,
            )
        except SpecError as exc:
            raise AgentFormatError(f"{str(self.path)!r}: {exc}") from None
        self._check_spaces(policy.observation_space.shape, policy.action_space.shape)
        return policy

    def legacy_message(self) -> str:
        """Why a legacy agent needs the trust opt-in (the text of :class:`UntrustedAgentError`)."""
        return (
            f"agent {str(self.path)!r} is a legacy agent (format 1): its {MODEL_FILE} is a "
            f"pickled SB3 archive, and unpickling runs any code its author put in it. Load "
            f"it only if you trust where it came from: --trust-agent (trust=True in the "
            f"API); or convert it once to the safe format with "
            f"`vibrogym convert --trust-agent DIR` (which asks for the same trust)"
        )

    def load_model(self, env=None, device: str = "cpu", *, trust: bool = False):
        """Unpickle and return the legacy SB3 model (``model.zip``; needs ``trust=True``).

        Raises :class:`UntrustedAgentError` without ``trust`` (see the module docstring).
        """
        from vibrogym.agents.train import algo_class

        if not (self.path / MODEL_FILE).is_file():
            raise AgentFormatError(
                f"{str(self.path)!r} has no {MODEL_FILE} (a safe-format agent: use load_policy)"
            )
        if not trust:
            raise UntrustedAgentError(self.legacy_message())
        try:
            model = algo_class(self.algo).load(self.path / MODEL_FILE, env=env, device=device)
        except Exception as exc:  # noqa: BLE001  (any failure to read the file is the file's)
            raise AgentFormatError(
                f"{str(self.path)!r}: {MODEL_FILE} cannot be loaded as a {self.algo} model "
                f"(agent.json's algo) - truncated, or saved by another algorithm? "
                f"({type(exc).__name__}: {exc})"
            ) from exc
        self._check_spaces(model.observation_space.shape, model.action_space.shape)
        return model

    def make_env(self, **overrides):
        """``gymnasium.make(env_id, **env_kwargs)`` with the agent's env arguments."""
        import gymnasium as gym

        from vibrogym.envs.catalog import check_env_id

        return gym.make(
            check_env_id(self.env_id, field="agent.json env_id"), **{**self.env_kwargs, **overrides}
        )

    @property
    def observation_scaled(self) -> bool:
        """Whether it was trained on the scaled observations of :mod:`vibrogym.envs.observation`:
        ``agent.json``'s ``observation_scaled``; without one (agents saved before the flag, a
        hand-written ``agent.json``), whether its ``env_version`` (the version it trained on)
        is :data:`~vibrogym.envs.observation.SCALED_SINCE_VERSION` or later: every vibrogym
        agent trained on v1 saw scaled observations, every v0 agent physical units."""
        from vibrogym.envs.observation import SCALED_SINCE_VERSION

        if "observation_scaled" in self.metadata:
            return bool(self.metadata["observation_scaled"])
        version = self.env_version
        return isinstance(version, int) and version >= SCALED_SINCE_VERSION

    def controller(self, env=None, *, trust: bool = False) -> AgentController:
        """The agent as a controller; checks the spaces against ``env`` when given.

        Safe-format agents are rebuilt without unpickling; a legacy agent needs
        ``trust=True`` (:class:`UntrustedAgentError` otherwise).

        An agent trained before the observations were scaled gets them multiplied back by the
        env's ``observation_scale`` (:class:`AgentController`'s ``legacy_scale``)."""
        model = self.load_model(trust=trust) if self.is_legacy else self.load_policy()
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
                raise ShapeError(
                    f"agent {str(self.path)!r} expects observations {model.observation_space.shape} "
                    f"and actions {model.action_space.shape}, the env has {obs.shape} and "
                    f"{act.shape} (was it trained with env_kwargs {self.env_kwargs}?)"
                )
        return AgentController(model, self.normalization(), name=self.name, legacy_scale=legacy)


def conversion_hint(path) -> str:
    """A note for an error message when ``path`` is what ``vibrogym convert`` turns into an
    agent directory: an SB3 ``.zip`` or an rl-zoo3 run directory (``args.yml`` in it or in
    its ``<env name>/``); ``""`` otherwise."""
    p = Path(path)
    if p.suffix == ".zip" and p.is_file():
        return (
            " (a bare SB3 .zip; an agent directory holds agent.json with its weights, "
            "written by `vibrogym train`, or by `vibrogym convert --from-sb3 ZIP --algo "
            "ALGO --env ID --output DIR --trust-agent` from the zip)"
        )
    if p.is_dir() and ((p / "args.yml").is_file() or any(p.glob("*/args.yml"))):
        return (
            f" (an rl-zoo3 run: convert it once with `vibrogym convert --from-zoo "
            f"{str(p)} --output DIR --trust-agent`)"
        )
    return ""


def is_agent_dir(path) -> bool:
    """Whether ``path`` looks like an agent directory (has an ``agent.json``); cheap check."""
    p = Path(path)
    return p.is_dir() and (p / META_FILE).is_file()


def _write_safe(p: Path, policy, meta: dict) -> None:
    """Weights and ``agent.json`` (format 2, with the policy spec) of ``policy`` in ``p``."""
    from vibrogym.agents.safe_policy import policy_spec, save_weights

    meta = {**meta, "format_version": FORMAT_VERSION, "policy_spec": policy_spec(policy)}
    save_weights(policy, p / WEIGHTS_FILE)
    (p / META_FILE).write_text(json.dumps(_jsonable(meta), indent=2) + "\n", encoding="utf-8")


def save_agent(
    path: str | Path,
    model,
    config: AgentConfig,
    *,
    vec_normalize=None,
    seed: int | None = None,
    metrics: dict | None = None,
    evaluation: dict | None = None,
    name: str | None = None,
    normalization: ObsNormalization | None = None,
    extra: dict | None = None,
) -> SavedAgent:
    """Write an agent directory at ``path`` in the safe format (created; existing agent
    files overwritten, a legacy ``model.zip`` removed).

    The normalisation is ``normalization`` if given, else ``vec_normalize``'s statistics;
    ``extra`` adds fields to ``agent.json`` (e.g. ``selection``)."""
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    norm = normalization
    if norm is None and vec_normalize is not None:
        norm = ObsNormalization.from_vec_normalize(vec_normalize)
    if norm is not None:
        norm.save(p / NORM_FILE)
    elif (p / NORM_FILE).exists():
        (p / NORM_FILE).unlink()
    if (p / MODEL_FILE).exists():
        (p / MODEL_FILE).unlink()
    (p / CONFIG_FILE).write_text(
        yaml.safe_dump({config.env_id: config.to_dict()}, sort_keys=False), encoding="utf-8"
    )
    meta = new_agent_meta(
        model,
        name=name,
        algo=config.algo,
        policy=config.policy,
        env_id=config.env_id,
        env_kwargs=config.env_kwargs,
        normalize=norm is not None,
        seed=seed,
        evaluation=evaluation,
        metrics=metrics,
        extra=extra,
    )
    _write_safe(p, model.policy, meta)
    return SavedAgent.load(p)


def new_agent_meta(
    model,
    *,
    name: str | None,
    algo: str,
    policy: str,
    env_id: str,
    env_kwargs: dict,
    normalize: bool,
    seed: int | None,
    evaluation: dict | None = None,
    metrics: dict | None = None,
    extra: dict | None = None,
) -> dict:
    """``agent.json`` of an agent written now (:func:`save_agent`, and the imports of
    :mod:`vibrogym.agents.zoo`), less what :func:`_write_safe` adds (format version, policy
    spec).

    Parameters
    ----------
    model : the SB3 model (its ``num_timesteps`` and spaces are recorded).
    name : the submission name (None: none recorded).
    algo, policy : vibrogym's algorithm name and the policy alias (``MlpPolicy`` ...).
    env_id, env_kwargs : the env it trained on and its keyword arguments.
    normalize : whether observation normalisation statistics are written beside it.
    seed : the training seed (None: unknown).
    evaluation, metrics, extra : ``agent.json``'s evaluation settings, metrics and extra
        fields (e.g. ``selection``, ``source``).

    Returns
    -------
    dict
        The fields; ``observation_scaled`` is true: every env an agent is written for now
        scales its observations (an import checks that first,
        :func:`vibrogym.agents.zoo.observation_scaled_for`).
    """
    return {
        "format": FORMAT,
        "name": name,
        "algo": algo,
        "policy": policy,
        "env_id": env_id,
        "env_version": _env_version(env_id),
        "env_kwargs": env_kwargs,
        "normalize": bool(normalize),
        "observation_scaled": True,
        "num_timesteps": int(model.num_timesteps),
        "seed": seed,
        "observation_shape": list(model.observation_space.shape),
        "action_shape": list(model.action_space.shape),
        "versions": _versions(),
        "machine": describe(host=False),
        "evaluation": evaluation or {},
        "metrics": metrics or {},
        **(extra or {}),
    }


def convert_agent(
    path: str | Path, *, trust: bool = False, keep_legacy: bool = False
) -> SavedAgent:
    """Convert a legacy agent directory (pickled ``model.zip``) to the safe format in place.

    Loading the legacy model unpickles it, so this needs ``trust=True`` like any legacy
    load. Writes ``policy.safetensors`` and a format-2 ``agent.json`` (every other field
    kept); removes ``model.zip`` unless ``keep_legacy``. The converted agent predicts the
    same actions (the same tensors in the same architecture).
    """
    agent = SavedAgent.load(path)
    if not agent.is_legacy:
        return agent
    model = agent.load_model(trust=trust)
    meta = dict(agent.metadata)
    meta["versions"] = {**meta.get("versions", {}), "converted_with": _versions()}
    _write_safe(agent.path, model.policy, meta)
    if not keep_legacy:
        (agent.path / MODEL_FILE).unlink()
    return SavedAgent.load(agent.path)
