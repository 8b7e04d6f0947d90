"""Training envs that draw each episode's scenario from a task's training distribution.

A learner's env is the task's env (``Task.env_kwargs``, its episode length) plus the
*declared observation* ``Task.observation``: the env keywords that give learners the sensors
the classical rows read through the design interface (protocol v2: ``obs_actions`` on the
beam, the controller's own past commands; ``obs_speed`` on the AMB spindle, the tachometer).
:func:`training_env_kwargs` applies them; an agent may add its own observation settings
(``obs_window``) but not contradict the declaration (:func:`check_learner_kwargs`;
:meth:`vibrogym.tasks.Task.learner_env_kwargs` merges an agent's own keywords under them).
"""

from __future__ import annotations

import gymnasium as gym

from vibrogym.envs.adapters import scenario_generator
from vibrogym.errors import ParameterError

__all__ = [
    "LEARNER_SENSORS",
    "SampledScenarios",
    "check_learner_kwargs",
    "make_training_env",
    "make_training_vec_env",
    "training_env_kwargs",
]

#: Env keywords that add a sensor to the default observation (off by default). A learner on a
#: task may switch one on only where the task's ``observation`` declares it.
LEARNER_SENSORS = ("obs_actions", "obs_speed")


def check_learner_kwargs(task, env_kwargs, where: str = "env_kwargs") -> None:
    """Refuse learner env keywords that contradict the task's declared observation.

    Parameters
    ----------
    task : Task
        The task (``task.observation``: the keywords its learners' envs get).
    env_kwargs : dict
        The learner's own env keyword arguments (e.g. an agent config's ``env_kwargs``).
    where : str
        How the error names them.

    Raises
    ------
    ParameterError
        A key of ``task.observation`` set to another value, or a :data:`LEARNER_SENSORS`
        keyword switched on that the task does not declare (a sensor the classical rows of
        its board do not have either).
    """
    declared = dict(task.observation)
    bad = [
        f"{k} = {v!r} (the task declares {declared[k]!r})"
        for k, v in env_kwargs.items()
        if k in declared and v != declared[k]
    ]
    bad += [
        f"{k} = {v!r} (the task does not declare it)"
        for k, v in env_kwargs.items()
        if k in LEARNER_SENSORS and k not in declared and v not in (False,)
    ]  # np.False_ too
    if bad:
        raise ParameterError(
            f"task {task.name!r} declares the learner observation {declared}; {where} "
            f"sets {', '.join(bad)}: drop the key (the task's value applies)"
        )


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
    """The task's env keyword arguments, declared learner observation (``task.observation``)
    and episode length, overridden by ``env_kwargs``.

    Parameters
    ----------
    task : Task
        The task.
    **env_kwargs
        Env keyword arguments that override the task's; those that contradict its declared
        observation are refused (:func:`check_learner_kwargs`).

    Returns
    -------
    dict
        ``gymnasium.make`` keyword arguments.

    Raises
    ------
    ParameterError
        See :func:`check_learner_kwargs`.
    """
    check_learner_kwargs(task, env_kwargs)
    return {
        **task.env_kwargs,
        **task.observation,
        "episode_length_s": task.episode_length_s,
        **env_kwargs,
    }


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

    return SampledScenarios(
        gym.make(task.env_id, **training_env_kwargs(task, **env_kwargs)), task.training
    )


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
    return gym.make_vec(
        task.env_id,
        num_envs=int(num_envs),
        vectorization_mode="vector_entry_point",
        scenario_sampler=task.training,
        **extra,
        **training_env_kwargs(task, **env_kwargs),
    )
