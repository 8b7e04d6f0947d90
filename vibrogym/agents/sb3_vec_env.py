"""A stable-baselines3 ``VecEnv`` over a vibrogym native vector env (imports SB3).

SB3 cannot step a Gymnasium ``VectorEnv`` directly. :class:`VibroVecEnv` runs the native
vector env (:class:`~vibrogym.envs.adapters.CoreVectorEnv`) in ``AutoresetMode.SAME_STEP``
and translates its outputs into SB3's contract (``common/vec_env/base_vec_env.py``):

* ``reset() -> obs`` (``reset_infos`` holds one dict per copy); seeds set by
  ``seed(s)`` give copy ``i`` the seed ``s + i`` (the native env's and SB3's convention).
* ``step_wait() -> (obs, rewards float32[n], dones bool[n], infos: list of n dicts)``; all
  copies are stepped by one call of the native env (array operations, no Python loop over
  copies). For every copy that finished, ``obs[i]`` is already the reset observation,
  ``infos[i]["terminal_observation"]`` is the final one and ``infos[i]["TimeLimit.truncated"]``
  is true when it ended by the time limit and not by termination (PPO bootstraps only then).
* ``get_attr`` / ``set_attr`` / ``env_method`` act on the one native env that holds all
  copies: ``get_attr`` returns its attribute once per requested index; ``set_attr`` changes
  it for all copies (a subset of indices is refused); ``env_method`` calls the method once
  and returns its result once per requested index.
* ``env_is_wrapped`` is false for every wrapper: the native env has no Gymnasium wrappers.
  Wrap the adapter in ``VecMonitor`` for episode statistics (``make_sb3_vec_env`` does).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

import vibrogym  # noqa: F401  (registers the envs)
from vibrogym.agents.hyperparams import check_env_id
from vibrogym.errors import ParameterError


class VibroVecEnv(VecEnv):
    """SB3 ``VecEnv`` adapter over a native vibrogym vector env (see the module docstring).

    Parameters
    ----------
    venv : a native vibrogym ``VectorEnv`` created with ``autoreset_mode=SAME_STEP``.
    info_keys : per-copy ``info`` keys of the native env copied into every step's info
        dicts (default none: building dicts is the only per-copy Python work per step).
    """

    def __init__(self, venv: gym.vector.VectorEnv, info_keys: Sequence[str] = ()):
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ParameterError(
                f"the native vector env must use autoreset_mode=SAME_STEP, got {mode!r}"
            )
        shape = venv.single_action_space.shape
        if shape is None:
            raise ParameterError(
                f"the native vector env's action space {venv.single_action_space} has no shape"
            )
        self.venv = venv
        self.info_keys = tuple(info_keys)
        self._actions: np.ndarray | None = None
        self._action_shape: tuple[int, ...] = shape
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # -- core API -----------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options
        # a native vector env takes one seed per copy (as SyncVectorEnv does), which
        # VectorEnv.reset's declared ``seed: int | None`` does not say
        reset: Callable[..., tuple[np.ndarray, dict[str, Any]]] = self.venv.reset
        if all(not o for o in options):
            obs, infos = reset(seed=seeds)
        elif all(o == options[0] for o in options):
            obs, infos = reset(seed=seeds, options=dict(options[0]))
        else:  # different scenarios per copy: reset each group of equal options by mask
            for opt in {repr(o): o for o in options}.values():
                mask = np.array([o == opt for o in options])
                obs, infos = reset(seed=seeds, options={**opt, "reset_mask": mask})
        self.reset_infos = self._split(infos, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape((self.num_envs,) + self._action_shape)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        out = self._split(infos, np.ones(self.num_envs, dtype=bool))
        if dones.any():
            final_obs = infos["final_obs"]
            for i in np.flatnonzero(dones):  # only the copies that just finished
                out[i]["terminal_observation"] = final_obs[i]
                out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, out

    def _split(self, infos: dict, mask: np.ndarray) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key in self.info_keys:
            if key not in infos:
                raise ParameterError(
                    f"info key {key!r} is not one of {sorted(k for k in infos if not k.startswith('_'))}"
                )
            values = infos[key]
            for i in np.flatnonzero(mask & infos.get("_" + key, mask)):
                out[i][key] = values[i]
        return out

    def close(self) -> None:
        self.venv.close()

    # -- attributes and methods ---------------------------------------------------------
    def _indices(self, indices) -> list[int]:
        idx = list(self._get_indices(indices))
        for i in idx:
            if not 0 <= i < self.num_envs:
                raise IndexError(f"env index {i} is outside [0, {self.num_envs})")
        return idx

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}) on a subset of copies: the native vector "
                "env shares its attributes between all copies"
            )
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices=None, **method_kwargs
    ) -> list[Any]:
        idx = self._indices(indices)
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        frames = self.venv.render()
        if frames is None:
            raise RuntimeError("the native vector env rendered nothing in render_mode 'rgb_array'")
        return [np.asarray(f) for f in frames]

    @property
    def unwrapped_native(self) -> gym.vector.VectorEnv:
        """The native vibrogym vector env inside."""
        return self.venv


def make_native_vec_env(
    env_id: str,
    n_envs: int,
    env_kwargs: dict | None = None,
    autoreset_mode=AutoresetMode.SAME_STEP,
    scenario_sampler=None,
) -> gym.vector.VectorEnv:
    """``gymnasium.make_vec(env_id, n_envs, "vector_entry_point", autoreset_mode=...)``;
    ``scenario_sampler`` (e.g. a task's training distribution): every copy's reset draws its
    own scenario from it (:class:`~vibrogym.envs.adapters.CoreVectorEnv`)."""
    check_env_id(env_id)
    spec = gym.spec(env_id)
    if spec.vector_entry_point is None:
        raise ParameterError(f"env {env_id!r} has no native vector implementation")
    extra = {} if scenario_sampler is None else {"scenario_sampler": scenario_sampler}
    return gym.make_vec(
        env_id,
        num_envs=int(n_envs),
        vectorization_mode="vector_entry_point",
        autoreset_mode=autoreset_mode,
        **extra,
        **dict(env_kwargs or {}),
    )


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict | None = None,
    info_keys: Sequence[str] = (),
    monitor: bool = True,
    scenario_sampler=None,
) -> VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` copies of ``env_id`` (native vector env inside),
    wrapped in ``VecMonitor`` when ``monitor``; ``seed`` seeds copy ``i`` with ``seed + i``
    at the first ``reset()``; ``scenario_sampler``: see :func:`make_native_vec_env`."""
    venv: VecEnv = VibroVecEnv(
        make_native_vec_env(env_id, n_envs, env_kwargs, scenario_sampler=scenario_sampler),
        info_keys,
    )
    if seed is not None:
        venv.seed(int(seed))
    if monitor:
        venv = VecMonitor(venv)
    return venv
