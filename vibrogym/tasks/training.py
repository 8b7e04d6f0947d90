"""Training envs that draw each episode's scenario from a task's training distribution."""

from __future__ import annotations

import gymnasium as gym

from vibrogym.envs.adapters import scenario_generator

__all__ = ["SampledScenarios", "make_training_env", "make_training_vec_env",
           "training_env_kwargs"]


class SampledScenarios(gym.Wrapper):
    """Resets the wrapped env with a fresh draw of ``distribution`` on every episode.

    The draws come from the wrapper's own generator, seeded by ``reset(seed=...)``
    (:func:`~vibrogym.envs.adapters.scenario_generator`: ``SeedSequence([seed, 1])``, so it
    never shares the env's noise stream); ``options``
    given to ``reset`` override the drawn keys. The last draw is in :attr:`scenario` and
    ``info["scenario"]``. Several copies seeded ``seed + i`` (Gymnasium's vector envs do
    this) draw different event times and amplitudes, so they are not in lockstep. The
    native vector envs do the same per copy with ``scenario_sampler=`` (see
    :func:`make_training_vec_env`): copy ``i`` seeded ``s + i`` reproduces this wrapper
    seeded ``s + i``.

    Parameters
    ----------
    env : gymnasium.Env
        The env to wrap.
    distribution : TrainingDistribution
        What each episode's scenario is drawn from.
    """

    def __init__(self, env: gym.Env, distribution):
        super().__init__(env)
        self.distribution = distribution
        self._rng = scenario_generator(None)
        self.scenario: dict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = scenario_generator(seed)
        self.scenario = {**self.distribution.sample(self._rng), **(options or {})}
        obs, info = self.env.reset(seed=seed, options=self.scenario)
        info["scenario"] = self.scenario
        return obs, info


def training_env_kwargs(task, **env_kwargs) -> dict:
    """The task's env keyword arguments and episode length, overridden by ``env_kwargs``.

    Parameters
    ----------
    task : Task
        The task.
    **env_kwargs
        Env keyword arguments that override the task's.

    Returns
    -------
    dict
        ``gymnasium.make`` keyword arguments.
    """
    return {**task.env_kwargs, "episode_length_s": task.episode_length_s, **env_kwargs}


def make_training_env(task, **env_kwargs) -> SampledScenarios:
    """``gymnasium.make`` of the task's env, wrapped in :class:`SampledScenarios` with its
    training distribution.

    Parameters
    ----------
    task : Task
        The task.
    **env_kwargs
        Env keyword arguments that override the task's (:func:`training_env_kwargs`).

    Returns
    -------
    SampledScenarios
    """
    import vibrogym  # noqa: F401  (registers the envs)

    return SampledScenarios(gym.make(task.env_id, **training_env_kwargs(task, **env_kwargs)),
                            task.training)


def make_training_vec_env(task, num_envs: int, *, autoreset_mode=None, **env_kwargs):
    """The task's *native* vector env (``gymnasium.make_vec``, ``vector_entry_point``) whose
    copies draw every episode from the training distribution
    (:class:`~vibrogym.envs.adapters.CoreVectorEnv`'s ``scenario_sampler``): each copy its
    own generator, copy ``i`` seeded ``s + i`` as :func:`make_training_env` seeded ``s + i``.

    Parameters
    ----------
    task : Task
        The task.
    num_envs : int
        Number of copies.
    autoreset_mode : gymnasium.vector.AutoresetMode, optional
        Default: Gymnasium's ``NEXT_STEP``.
    **env_kwargs
        Env keyword arguments that override the task's (:func:`training_env_kwargs`).

    Returns
    -------
    gymnasium.vector.VectorEnv
        The env's native vector env (:class:`~vibrogym.envs.adapters.CoreVectorEnv`).
    """
    import vibrogym  # noqa: F401  (registers the envs)

    extra = {} if autoreset_mode is None else {"autoreset_mode": autoreset_mode}
    return gym.make_vec(task.env_id, num_envs=int(num_envs),
                        vectorization_mode="vector_entry_point", scenario_sampler=task.training,
                        **extra, **training_env_kwargs(task, **env_kwargs))
