"""vibrogym: Gymnasium benchmark suite for active vibration control.

``import vibrogym`` makes the envs (``vibrogym/InvertedL-v1`` ...) available to
``gymnasium.make`` / ``gymnasium.make_vec`` in either import order, without importing
Gymnasium itself (so ``import vibrogym.plants.linear`` stays numpy/scipy only):

* Gymnasium already imported: the envs are registered at once.
* Gymnasium not yet imported: a one-shot import hook (:class:`_RegisterAfterGymnasium`, a
  ``sys.meta_path`` finder wrapping Gymnasium's own loader) registers them right after
  ``gymnasium`` has finished importing, and removes itself.

Gymnasium 1.x has no plugin entry points; its ``"module:EnvId"`` syntax
(``gym.make("vibrogym:vibrogym/InvertedL-v1")``) also works, since importing ``vibrogym``
then runs the branch above. The registration itself is :func:`vibrogym.envs.register_envs`
(run at the end of ``vibrogym.envs``' own import).

``vibrogym.rollout(env, controller, seed=None, options=None)`` plays a controller through an
episode (see :mod:`vibrogym.rollout`); ``vibrogym.baselines.make(name, env)`` designs the
classical baselines.
"""

__version__ = "0.1.0"

import importlib
import importlib.abc
import sys


def _register() -> None:
    """Import :mod:`vibrogym.envs`, which registers every env at the end of its import
    (nothing to do when that import is already under way: it registers when it finishes)."""
    if "vibrogym.envs" not in sys.modules:
        importlib.import_module("vibrogym.envs")


class _RegisteringLoader(importlib.abc.Loader):
    """Gymnasium's own loader, followed by :func:`_register` once the module has executed."""

    def __init__(self, loader):
        self._loader = loader

    def __getattr__(self, name):  # is_package, get_resource_reader ...: Gymnasium's loader
        return getattr(self._loader, name)

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        module.__loader__ = module.__spec__.loader = self._loader  # leave no trace
        self._loader.exec_module(module)
        _register()


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """A one-shot ``sys.meta_path`` finder: when ``gymnasium`` is first imported it removes
    itself, lets the remaining finders find Gymnasium and wraps the loader they return in
    :class:`_RegisteringLoader`."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        for finder in sys.meta_path:
            spec = (
                finder.find_spec(fullname, path, target) if hasattr(finder, "find_spec") else None
            )
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _RegisteringLoader(spec.loader)
                return spec
        return None


if "gymnasium" in sys.modules:
    _register()
elif not any(isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())

from vibrogym.rollout import Episode, rollout  # noqa: E402  (the function shadows the module name)

__all__ = ["Episode", "rollout", "__version__"]
