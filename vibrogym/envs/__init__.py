"""Gymnasium environments of vibrogym, registered on ``import vibrogym``.

| id | module |
|---|---|
| ``vibrogym/InvertedL-v0`` | :mod:`vibrogym.envs.inverted_l` |
| ``vibrogym/ViscoelasticBeam-v0`` | :mod:`vibrogym.envs.beam` |
| ``vibrogym/AMBSpindle-v0`` | :mod:`vibrogym.envs.amb` |
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {
    "vibrogym/InvertedL-v0": ("vibrogym.envs.inverted_l:InvertedLEnv",
                              "vibrogym.envs.inverted_l:InvertedLVectorEnv"),
    "vibrogym/ViscoelasticBeam-v0": ("vibrogym.envs.beam:ViscoelasticBeamEnv",
                                     "vibrogym.envs.beam:ViscoelasticBeamVectorEnv"),
    "vibrogym/AMBSpindle-v0": ("vibrogym.envs.amb:AMBSpindleEnv",
                               "vibrogym.envs.amb:AMBSpindleVectorEnv"),
}


def register_envs() -> None:
    """Register every env id with Gymnasium (idempotent).

    ``max_episode_steps`` is None: each env truncates itself at its ``episode_length_s``, so a
    user-chosen length is not overridden by a default ``TimeLimit``.
    """
    for env_id, (entry, vector_entry) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry, vector_entry_point=vector_entry,
                         max_episode_steps=None)
