"""Generic adapters from a :class:`~vibrogym.envs.batched.BatchedCore` to Gymnasium.

* :class:`CoreEnv`: a ``gymnasium.Env`` holding a core with one copy.
* :class:`CoreVectorEnv`: a native ``gymnasium.vector.VectorEnv`` holding a core with
  ``num_envs`` copies, stepped by array operations (no Python loop over copies).

Both own the parts that every env shares: seeding (``reset(seed=s)`` seeds the single env
with ``s`` and copy ``i`` of a vector env with ``s + i``, like Gymnasium's
``SyncVectorEnv``), per-copy noise streams (:class:`~vibrogym.envs.batched.NoiseStreams`),
action checks and amplifier saturation, and truncation at the episode length: the envs
truncate themselves (their spec has ``max_episode_steps=None``), so a user-chosen
``episode_length_s`` is honoured without a conflicting ``TimeLimit`` wrapper.

Misuse is refused, never reinterpreted: a seed must be None or an integer >= 0 (a list of
them for a vector env), ``options`` a dict, an action real numbers of the right shape
(strings, bools, complex numbers, dicts, ragged lists raise
:class:`~vibrogym.errors.ActionError`), and the single env's ``step`` after the episode
ended (terminated or truncated) raises :class:`~vibrogym.errors.EnvStateError` until the
next ``reset()``.

``info`` keys (single env: scalars/arrays of one copy; vector env: arrays with a leading
copy axis and a boolean mask ``_key`` each): the core's keys (see each env's docstring) plus
``saturated`` (bool per actuator: the action was clipped to [-1, 1]).

Array hooks of :class:`CoreVectorEnv`: the autoreset and truncation bookkeeping runs on host
numpy arrays; what touches the core's observations, rewards and actions goes through a few
small methods (:meth:`CoreVectorEnv._check_action`, ``_to_out``, ``_copy``, ``_zero_where``,
``_outputs``), which the torch backend (:mod:`vibrogym.envs.torch_backend`) overrides to
keep those on its device; the step logic itself exists once.
"""

from __future__ import annotations

from typing import Any, Callable, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from vibrogym.envs.batched import _WITHIN_ONE, BatchedCore, Core, NoiseStreams, check_action
from vibrogym.errors import (
    EnvStateError,
    ParameterError,
    check_choice,
    check_int,
    check_mapping,
    check_seed,
)

#: Most copies of one native vector env (the torch backend's benchmarks use 16,384; a
#: bound on the arrays that ``num_envs`` sizes).
MAX_NUM_ENVS = 1 << 22
#: Values of ``design_model(coordinates=...)``.
COORDINATES = ("scaled", "model")
_NOT_RESET = "call reset() before step()"
_ENDED = "the episode has ended (terminated or truncated): call reset() before stepping again"


class _DesignAccess:
    """What a classical controller may read from an env (delegated to the core)."""

    core: Core

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return self.core.dt

    @property
    def action_scale(self) -> np.ndarray:
        """Physical actuator units per unit of normalised action."""
        return self.core.action_scale

    @property
    def episode_steps(self) -> int:
        """Control steps of one episode (``episode_length_s`` over :attr:`dt`, rounded); the
        env truncates itself after them."""
        return int(self.core.episode_steps)

    @property
    def config(self):
        """The env's configuration: the frozen, validated
        :class:`~vibrogym.envs.config.EnvConfig` of its keyword arguments (defaults filled
        in, SI units; gymnax's ``EnvParams``), e.g. ``env.unwrapped.config.obs_window``."""
        return self.core.config

    def design_model(self, *, coordinates: str = "scaled", **kwargs):
        """The env's published design model (see the env's docstring); never the hidden truth.

        ``coordinates="scaled"`` (default): the model in well-scaled states
        (:meth:`~vibrogym.plants.linear.LinearModel.scaled` with the reward's output
        weights, ``sqrt(diag(Q))``), so that python-control's
        ``dlqr(Ad, Bd, C.T @ Q @ C, R)`` works as written; ``state_scale`` maps back
        (``x_model = state_scale * x``). ``"model"``: the env's own coordinates (modal or
        physical, see its docstring). Same poles and input-output behaviour either way.
        Other keywords: the env's (:meth:`design_options`).
        """
        check_choice("coordinates", coordinates, COORDINATES)
        model = self.core.design_model(**kwargs)
        if coordinates == "model":
            return model
        q = np.sqrt(np.abs(np.diag(self.core.cost_weights()[0])))
        weight = np.zeros(model.n_outputs)  # outputs beyond the cost's (the beam's
        weight[: q.size] = q[: model.n_outputs]  # all_outputs) keep the same states
        return model.scaled(weight)

    def design_options(self) -> dict:
        """The keyword arguments :meth:`design_model` accepts, with their defaults (what a
        baseline's design-model options may name)."""
        return {**self.core.design_options(), "coordinates": "scaled"}

    def design_prior(self):
        """What the plant declares about its uncertainty beyond the nominal design model: a
        :class:`~vibrogym.envs.contracts.DesignPrior` (design-model keyword ranges and
        published alternative models, the grid of the equal-prior designs), or None."""
        return self.core.design_prior()

    def cost_weights(self):
        """``(Q, R)`` in physical units: ``reward = -reward_scale * (y'Qy + u'Ru)``."""
        return self.core.cost_weights()

    def design_weights(self):
        """``(Q, R)`` the model-based baselines design with (default: :meth:`cost_weights`)."""
        return self.core.design_weights()

    def performance_model(self, *, coordinates: str = "scaled", **kwargs):
        """The outputs the reward weighs on the states of :meth:`design_model` with the same
        ``coordinates`` and keywords (None: the measured outputs themselves; see
        :meth:`BatchedCore.performance_model`)."""
        check_choice("coordinates", coordinates, COORDINATES)
        perf = self.core.performance_model(**kwargs)
        if perf is None or coordinates == "model":
            return perf
        return perf.with_state_scale(self.design_model(**kwargs).state_scale)

    def design_noise(self) -> dict:
        """Nominal noise levels for model-based designs.

        Returns
        -------
        dict
            ``disturbance_std`` ((q,), the units of the design model's disturbance inputs,
            N on every env) and ``sensor_std`` ((p,), the sensors' units: V, microstrain, m),
            as each env documents them; ``W`` ((q, q), their squares: the covariance of the
            held disturbance samples) and ``V`` ((p, p), the sensor noise covariance), both
            diagonal, hence exactly symmetric. The state-noise covariance ``Ed W Ed'`` of a
            discretized design model is
            :meth:`~vibrogym.plants.linear.DiscreteModel.process_noise_covariance`.
        """
        noise = dict(self.core.design_noise())
        d_std = np.atleast_1d(np.asarray(noise["disturbance_std"], dtype=float))
        s_std = np.atleast_1d(np.asarray(noise["sensor_std"], dtype=float))
        return {**noise, "W": np.diag(d_std**2), "V": np.diag(s_std**2)}

    @property
    def sensor_noise_std(self) -> float:
        """The configured measurement noise standard deviation of each sensor, in the
        sensor's unit (V on the inverted L, microstrain on the beam, m on the AMB): the env
        keyword ``sensor_noise_std`` (old names ``sensor_noise_v`` / ``sensor_noise`` /
        ``sensor_noise_m``, the catalog's ``sensor_noise_kwarg``, kept as aliases). Not the
        design noise of :meth:`design_noise`."""
        return float(self.core.sensor_noise_std)

    def design_parameters(self) -> dict:
        """The plant's nominal design facts a designer may know, per plant (the keys are
        documented in each core's ``design_parameters``; the beam has none)."""
        return self.core.design_parameters()

    def evaluation_hints(self, i: int = 0):
        """What the evaluation needs to score copy ``i``'s episode (not shown to controllers):
        a :class:`~vibrogym.envs.contracts.EvaluationHints`; read it when the episode has
        ended, before the copy restarts."""
        return self.core.evaluation_hints(i)

    @property
    def observation_scale(self) -> np.ndarray:
        """Physical units per unit of each observation entry (read-only, float64): the
        declared scales of :mod:`vibrogym.envs.observation` (``obs * observation_scale`` is
        the measurement in the units of :meth:`design_model`)."""
        return self.core.obs_map.scale

    @property
    def observation_layout(self) -> dict:
        """Where each block of the observation lies: ``{"sensors" | "state": slice}`` and,
        with the learner options, ``"actions"`` (``obs_actions``) or ``"speed"``
        (``obs_speed``) after it (:attr:`vibrogym.envs.observation.ObservationMap.layout`; a
        copy). A controller that reads the measurements only takes the first block."""
        return dict(self.core.obs_map.layout)

    @property
    def observation_mode(self) -> str:
        """``"sensors"`` or ``"state"`` (the oracle setting), see :mod:`vibrogym.envs.observation`."""
        return self.core.obs_map.mode


class OracleAccess:
    """PRIVILEGED information about the simulation's truth, for **bounds only**.

    Classical baselines and agents must not use it (they get the design interface); the
    upper-bound controllers of :mod:`vibrogym.baselines.bounds` (registered with
    ``kind="bound"``) read the truth through these named methods instead of reaching into
    the core. ``i`` selects the copy of a vector env (0 for the single env). The AMB env has
    ``oracle_params``, ``oracle_state`` and ``oracle_disturbances`` only (the others raise
    ``AttributeError``; ``oracle_disturbances`` exists on the AMB only).

    * ``oracle_params(i)``: the true, current physical parameters (e.g. the payload).
    * ``oracle_model(i, **params)``: the simulation's own discrete model (all modes, physical
      units) at the true or at given parameters.
    * ``oracle_performance_model(i, **params)``: the same model with the outputs the reward
      weighs (the measured ones, or the beam's tip deflection by default).
    * ``oracle_state(i)``: the simulation state now.
    * ``oracle_noise(i)``: the true noise levels of the episode.
    * ``oracle_state_map(old, new)``: the state map the simulation applies at a parameter
      change (inverted-L payload changes).
    * ``oracle_disturbances(i)``: the exogenous forces now (AMB: unbalance and its angle,
      external bearing forces).
    """

    core: Core

    def oracle_params(self, i: int = 0) -> dict:
        return self.core.oracle_params(i)

    def oracle_model(self, i: int = 0, **params):
        return self.core.oracle_model(i, **params)

    def oracle_performance_model(self, i: int = 0, **params):
        return self.core.oracle_performance_model(i, **params)

    def oracle_state(self, i: int = 0) -> np.ndarray:
        return self.core.oracle_state(i)

    def oracle_noise(self, i: int = 0) -> dict:
        return self.core.oracle_noise(i)

    def oracle_state_map(self, old: dict, new: dict) -> np.ndarray:
        return self.core.oracle_state_map(old, new)

    def oracle_disturbances(self, i: int = 0) -> dict:
        return self.core.oracle_disturbances(i)


def scenario_generator(seed: int | None) -> np.random.Generator:
    """The generator of a copy's scenario draws for env seed ``seed``:
    ``SeedSequence([seed, 1])``, never the env's own noise stream (None: fresh entropy)."""
    return np.random.default_rng(None if seed is None else np.random.SeedSequence([int(seed), 1]))


def _check_render_mode(render_mode):
    if render_mode not in (None, "rgb_array"):
        raise ParameterError(f"render_mode = {render_mode!r} is not one of [None, 'rgb_array']")
    return render_mode


class CoreEnv(_DesignAccess, OracleAccess, gym.Env):
    """A single Gymnasium env over a batched core with one copy (subclasses set ``core_class``)."""

    core_class: type[BatchedCore]
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, **config):
        self.render_mode = _check_render_mode(render_mode)
        self.core = self.core_class(1, **config)
        self.metadata = {**type(self).metadata, "render_fps": self.core.render_fps}
        self.observation_space = self.core.single_observation_space
        self.action_space = self.core.single_action_space
        self._noise = NoiseStreams(1, self.core.noise_dim)
        self._shape = self.action_space.shape
        self._steps = 0
        self._reset_done = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=check_seed("seed", seed))
        idx = np.zeros(1, dtype=np.intp)
        self.core.reset_copies(idx, [self.np_random], options)
        self._noise.assign(idx, [self.np_random], self.core.noise_widths(idx))
        self._steps = 0
        self._reset_done = True
        info = self.core.info_copy(0)
        info["saturated"] = np.zeros(self._shape, dtype=bool)
        return self.core.observe()[0].copy(), info

    def step(self, action):
        # Lean on purpose (the single env's step is the hot path of most users): an in-range
        # float array goes to the core's compiled `step_one` when it has one, without the
        # float64 copy; the noise slice and the core's `info_copy` skip work in the usual case.
        if not self._reset_done:
            raise EnvStateError(_NOT_RESET if self._steps == 0 else _ENDED)
        core = self.core
        if (
            type(action) is np.ndarray
            and action.shape == self._shape
            and action.dtype.char in "fd"
            and all(map(_WITHIN_ONE, map(abs, action.tolist())))
        ):
            saturated = np.zeros(self._shape, dtype=bool)
            noise = self._noise.draw()
            done = core.step_one(action, noise)
            if done is None:
                reward, terminated = core.step(action.astype(np.float64)[None], noise)
                done = float(reward[0]), bool(terminated[0])
        else:
            a, saturated = check_action(action, self._shape)
            reward, terminated = core.step(a[None], self._noise.draw())
            done = float(reward[0]), bool(terminated[0])
        self._steps += 1
        info = core.info_copy(0)
        info["saturated"] = saturated
        truncated = self._steps >= core.episode_steps
        if done[1] or truncated:
            self._reset_done = False  # the episode is over: the next step needs a reset()
        return core.observe()[0].copy(), done[0], done[1], truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode='rgb_array'")
            return None
        return self.core.render_copy(0)


class CoreVectorEnv(_DesignAccess, OracleAccess, VectorEnv):
    """A native vector env over a batched core (subclasses set ``core_class``).

    Parameters
    ----------
    num_envs : number of copies.
    autoreset_mode : ``AutoresetMode.NEXT_STEP`` (default, Gymnasium's), ``SAME_STEP``
        (used by the stable-baselines3 adapter; the final observation goes to
        ``infos["final_obs"]``) or ``DISABLED`` (reset finished copies yourself with
        ``reset(options={"reset_mask": mask})``).
    render_mode : None or ``"rgb_array"``; ``render()`` returns a tuple of frames.

    scenario_sampler : None (default) or an object with ``sample(rng) -> dict`` (a task's
        training distribution, :class:`~vibrogym.tasks.distribution.TrainingDistribution`):
        every reset of a copy, explicit or autoreset, then runs a fresh draw
        ``sampler.sample(g_i)`` from copy ``i``'s own generator ``g_i`` (seeded
        :func:`scenario_generator` ``(s + i)`` by ``reset(seed=s)``, fresh entropy when never
        seeded), with the ``options`` of an explicit ``reset()`` overriding drawn keys. Copy
        ``i`` then reproduces the single env wrapped in
        :class:`~vibrogym.tasks.training.SampledScenarios` and seeded ``s + i``; the copies'
        last draws are in :attr:`scenarios`.

    Autoreset restarts a finished copy with the env's *default* scenario (the constructor's
    ``scenario``), or a new draw of ``scenario_sampler``, not with the ``options`` of the
    last ``reset()``, as Gymnasium's vector envs do; to run a scenario across autoresets,
    pass it as ``scenario=`` when making the env.
    **config : the env's keyword arguments (see the single env's docstring).
    """

    #: A :class:`~vibrogym.envs.batched.BatchedCore` subclass, or (the torch envs) a
    #: factory ``(num_envs, **config)`` of their device cores.
    core_class: Callable[..., Core]
    single_action_space: spaces.Box
    action_space: spaces.Box
    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        scenario_sampler=None,
        **config,
    ):
        check_int("num_envs", num_envs, 1, MAX_NUM_ENVS)
        try:
            autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ParameterError(
                f"autoreset_mode = {autoreset_mode!r} is not one of "
                f"{[m.value for m in AutoresetMode]}"
            ) from None
        self.render_mode = _check_render_mode(render_mode)
        self.num_envs = int(num_envs)
        self.core = self.core_class(self.num_envs, **config)
        self.metadata = {
            **type(self).metadata,
            "render_fps": self.core.render_fps,
            "autoreset_mode": autoreset_mode,
        }
        self.single_observation_space = self.core.single_observation_space
        self.single_action_space = self.core.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        # (batch_space of a Box is a Box; its stub returns the base Space)
        self.action_space = cast(spaces.Box, batch_space(self.single_action_space, self.num_envs))
        self._noise = NoiseStreams(self.num_envs, self.core.noise_dim)
        self._rngs: list = [None] * self.num_envs
        if scenario_sampler is not None and not callable(getattr(scenario_sampler, "sample", None)):
            raise ParameterError(
                f"scenario_sampler = {scenario_sampler!r} has no sample(rng) "
                f"method (e.g. a task's training distribution)"
            )
        self.scenario_sampler = scenario_sampler
        self._scenario_rngs: list = [None] * self.num_envs
        #: The scenario of each copy's running episode (``scenario_sampler`` draws; else None).
        self.scenarios: list = [None] * self.num_envs
        # step counters: copy i has taken `_t - _t0[i]` steps; `_t_trunc` is the first `_t`
        # at which some copy reaches the episode length (no per-copy work before it)
        self._t = 0
        self._t0 = np.zeros(self.num_envs, dtype=np.int64)
        self._t_trunc = 0
        self._pending = np.zeros(self.num_envs, dtype=bool)  # NEXT_STEP: reset on next call
        self._any_pending = False
        self._reset_done = False

    # -- helpers -------------------------------------------------------------------------
    def _seeds(self, seed):
        if not isinstance(seed, (list, tuple, np.ndarray)):
            first = check_seed("seed", seed)
            if first is None:
                return [None] * self.num_envs
            return [first + i for i in range(self.num_envs)]
        seeds = [check_seed(f"seed[{i}]", s) for i, s in enumerate(seed)]
        if len(seeds) != self.num_envs:
            raise ParameterError(
                f"seed has {len(seeds)} entries, expected num_envs = {self.num_envs}"
            )
        return seeds

    def _restart(self, idx: np.ndarray, options, seeds=None):
        for k, i in enumerate(idx):
            if seeds is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(None if seeds is None else seeds[k])[0]
        rngs = [self._rngs[i] for i in idx]
        if self.scenario_sampler is None:
            self.core.reset_copies(idx, rngs, options)
        else:  # one draw per copy from its own generator (a Python loop at resets only)
            for k, i in enumerate(idx):
                if seeds is not None or self._scenario_rngs[i] is None:
                    self._scenario_rngs[i] = scenario_generator(None if seeds is None else seeds[k])
                self.scenarios[i] = {
                    **self.scenario_sampler.sample(self._scenario_rngs[i]),
                    **(options or {}),
                }
                self.core.reset_copies(idx[k : k + 1], [rngs[k]], self.scenarios[i])
        self._noise.assign(idx, rngs, self.core.noise_widths(idx))
        self._t0[idx] = self._t
        self._t_trunc = int(self._t0.min()) + self.core.episode_steps

    def _infos(self, saturated) -> dict:
        infos = dict(self.core.info())
        infos["saturated"] = saturated
        mask = self._to_out(np.ones(self.num_envs, dtype=bool))
        infos.update({"_" + key: mask for key in infos})
        return infos

    # -- array hooks (numpy here; see the module docstring) -------------------------------
    #: ``(actions, shape) -> (clipped actions, saturated mask)`` (raises ActionError).
    _check_action = staticmethod(check_action)

    #: A host numpy array (masks, flags; a new one) as the env returns it (here: itself).
    _to_out: Callable[[np.ndarray], Any] = staticmethod(np.asarray)
    #: A copy of the core's observations (which it overwrites on the next step).
    _copy: Callable[[Any], Any] = staticmethod(np.ndarray.copy)

    def _zero_where(self, reward, mask: np.ndarray):
        """``reward`` with the entries of the host boolean ``mask`` set to 0."""
        return np.where(mask, 0.0, reward)

    def _outputs(self, obs, reward, terminated: np.ndarray, truncated: np.ndarray, infos) -> tuple:
        """``(obs, rewards, terminations, truncations, infos)`` as :meth:`step` returns them."""
        return obs.copy(), np.asarray(reward, dtype=np.float64), terminated, truncated, infos

    # -- VectorEnv API -------------------------------------------------------------------
    def reset(self, *, seed=None, options: dict | None = None):
        options = check_mapping("reset options", options, "a dict (scenario keys, reset_mask)")
        mask = options.pop("reset_mask", None)
        if mask is None:
            idx = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.dtype != bool:
                raise ParameterError(f"reset_mask must be booleans, got {mask.dtype} values")
            if mask.shape != (self.num_envs,):
                raise ParameterError(
                    f"reset_mask has shape {mask.shape}, expected ({self.num_envs},)"
                )
            idx = np.flatnonzero(mask)
        seeds = self._seeds(seed)
        self._restart(idx, options or None, [seeds[i] for i in idx] if seed is not None else None)
        self._pending[idx] = False
        self._any_pending = bool(self._pending.any())
        self._reset_done = True
        return (
            self._copy(self.core.observe()),
            self._infos(
                self._to_out(np.zeros((self.num_envs,) + self.single_action_space.shape, bool))
            ),
        )

    def step(self, actions):
        if not self._reset_done:
            raise EnvStateError(_NOT_RESET)
        a, saturated = self._check_action(actions, self.action_space.shape)
        mode = self.metadata["autoreset_mode"]
        pending = self._pending if self._any_pending else None  # (only set in NEXT_STEP)
        reward, terminated = self.core.step(a, self._noise.draw(pending))
        self._t += 1
        if self._t >= self._t_trunc:
            truncated = (self._t - self._t0) >= self.core.episode_steps
        else:
            truncated = np.zeros(self.num_envs, dtype=bool)
        if pending is not None:
            idx = np.flatnonzero(pending)
            self._restart(idx, None)
            reward = self._zero_where(reward, pending)
            terminated = terminated & ~pending
            truncated = truncated & ~pending
            saturated[self._to_out(pending)] = False
        obs = self.core.observe()
        infos = self._infos(saturated)
        if mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            if done.any():
                infos["final_obs"] = self._copy(obs)
                infos["_final_obs"] = self._to_out(done.copy())
                infos["final_info"] = {k: v for k, v in infos.items() if not k.startswith("final")}
                infos["_final_info"] = self._to_out(done.copy())
                self._restart(np.flatnonzero(done), None)
                obs = self.core.observe()
        elif mode == AutoresetMode.NEXT_STEP:
            self._pending = terminated | truncated
            self._any_pending = bool(self._pending.any())
        return self._outputs(obs, reward, terminated, truncated, infos)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode='rgb_array'")
            return None
        return tuple(self.core.render_copy(i) for i in range(self.num_envs))
