"""vibrogym: Gymnasium benchmark suite for active vibration control.

``import vibrogym`` registers the envs (``vibrogym/InvertedL-v0`` ...) with Gymnasium.
"""

__version__ = "0.1.0"

from vibrogym.envs import register_envs as _register_envs

_register_envs()
