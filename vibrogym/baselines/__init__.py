"""Classical baselines behind one controller interface.

``make(name, env, **options)`` designs a controller for an env; ``available(env)`` lists the
names (``open_loop``, ``lqg``, ``pole_placement`` ...), ``option_defaults(name, env)`` the
options of one. Controllers of your own: ``register`` and ``load_plugin`` (docs/plugins.md).
See :mod:`vibrogym.baselines.registry`.
"""

from vibrogym.baselines.base import BaseController, Controller
from vibrogym.baselines.registry import (
    available,
    check,
    describe,
    is_bound,
    load_plugin,
    make,
    option_defaults,
    physical,
    register,
)

__all__ = [
    "BaseController",
    "Controller",
    "available",
    "check",
    "describe",
    "is_bound",
    "load_plugin",
    "make",
    "option_defaults",
    "physical",
    "register",
]
