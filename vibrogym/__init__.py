"""vibrogym: Gymnasium benchmark suite for active vibration control.

``import vibrogym`` registers the envs (``vibrogym/InvertedL-v1`` ...) with Gymnasium.
``vibrogym.rollout(env, controller, seed=None, options=None)`` plays a controller through an
episode (see :mod:`vibrogym.rollout`); ``vibrogym.baselines.make(name, env)`` designs the
classical baselines.
"""

__version__ = "0.1.0"

from vibrogym.envs import register_envs as _register_envs

_register_envs()

from vibrogym.rollout import Episode, rollout  # noqa: E402  (the function shadows the module name)

__all__ = ["Episode", "rollout", "__version__"]
