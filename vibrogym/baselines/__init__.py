"""Classical baselines behind one controller interface.

``make(name, env, **options)`` designs a controller for an env; ``available(env)`` lists the
names (``open_loop``, ``lqg``, ``pole_placement`` ...). See :mod:`vibrogym.baselines.registry`.
"""

from vibrogym.baselines.base import BaseController, Controller
from vibrogym.baselines.registry import available, describe, make, register

__all__ = ["BaseController", "Controller", "available", "describe", "make", "register"]
