"""Training envs that draw each episode's scenario from a task's training distribution."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["SampledScenarios", "make_training_env"]


class SampledScenarios(gym.Wrapper):
    """Resets the wrapped env with a fresh draw of ``distribution`` on every episode.

    The draws come from the wrapper's own generator, seeded by the first ``reset(seed=...)``
    (``SeedSequence([seed, 1])``, so it never shares the env's noise stream); ``options``
    given to ``reset`` override the drawn keys. The last draw is in :attr:`scenario` and
    ``info["scenario"]``. Several copies seeded ``seed + i`` (Gymnasium's vector envs do
    this) draw different event times and amplitudes, so they are not in lockstep.
    """

    def __init__(self, env: gym.Env, distribution):
        super().__init__(env)
        self.distribution = distribution
        self._rng = np.random.default_rng()
        self.scenario: dict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
        self.scenario = {**self.distribution.sample(self._rng), **(options or {})}
        obs, info = self.env.reset(seed=seed, options=self.scenario)
        info["scenario"] = self.scenario
        return obs, info


def make_training_env(task, **env_kwargs) -> SampledScenarios:
    """``gymnasium.make`` of the task's env (its kwargs and episode length, overridden by
    ``env_kwargs``), wrapped in :class:`SampledScenarios` with its training distribution."""
    import vibrogym  # noqa: F401  (registers the envs)

    kwargs = {**task.env_kwargs, "episode_length_s": task.episode_length_s, **env_kwargs}
    return SampledScenarios(gym.make(task.env_id, **kwargs), task.training)
