"""Names of the classical baselines and how each is designed for an env.

``make(name, env, **options)`` designs a controller from what the env publishes (its design
model, sample time, action scale, reward weights and nominal noise levels), never from the
simulator's hidden state. ``available(env)`` lists the names that apply to an env;
``option_defaults(name, env)`` the options a baseline takes, which ``make`` checks before designing.

Controllers of your own (docs/plugins.md) register with :func:`register` in a module that
is either named on the command line (``--plugin my.module``, :func:`load_plugin`) or
advertised by an installed package in the entry-point group ``vibrogym.controllers``
(:data:`ENTRY_POINT_GROUP`). Both are imported in every worker process of a benchmark
too: :func:`load_plugin` records its modules in the environment variable
``VIBROGYM_PLUGINS``, which the workers inherit.

Every controller ``make`` returns sees the measurements in the physical units of the design
model and returns actions in the env's action space dtype (float32 for every vibrogym env):
it is wrapped in :class:`PhysicalObservation`, which multiplies the env's scaled observation
by the published ``env.observation_scale`` (:mod:`vibrogym.envs.observation`) and casts the
action the designed controller returns (its states stay float64: only the returned action is
rounded, as the env would otherwise receive float64 numbers outside its float32 space).
Controllers built directly (``LQGController.from_model`` ...) get the same with
:func:`physical`.

Kinds: ``kind="controller"`` (default) entries are competitors; ``kind="bound"`` entries
(:mod:`vibrogym.baselines.bounds`) are upper bounds that read privileged information through
the env's oracle interface (:class:`vibrogym.envs.adapters.OracleAccess`); the leaderboard
shows them as bounds, not as competitors (``describe()[name].kind``).
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Callable

import numpy as np

from vibrogym.baselines.base import BaseController, ControllerWrapper
from vibrogym.errors import OptionError, ParameterError, check_choice, did_you_mean

#: Entry-point group whose entries (a module, or a builder function) add controllers.
ENTRY_POINT_GROUP = "vibrogym.controllers"
#: Environment variable listing ``--plugin`` modules (comma-separated) for worker processes.
PLUGINS_ENV = "VIBROGYM_PLUGINS"
#: In ``forwards``: the builder passes its remaining options to ``env.design_model``.
DESIGN_MODEL = "design_model"


@dataclass(frozen=True)
class BaselineSpec:
    """One registered baseline: its builder ``builder(env_unwrapped, **options)``, a one-line
    description, the env ids it applies to (``None``: every env), and where a builder with
    ``**options`` forwards them (``forwards``: callables whose keyword parameters with
    defaults are options too, or :data:`DESIGN_MODEL`; ``fixed``: names the builder sets
    itself)."""

    name: str
    builder: Callable
    description: str
    env_ids: tuple[str, ...] | None = None
    kind: str = "controller"
    forwards: tuple = ()
    fixed: tuple[str, ...] = ()

    @property
    def is_bound(self) -> bool:
        """An upper bound (privileged information), not a competitor."""
        return self.kind == "bound"


#: Values of :attr:`BaselineSpec.kind`.
KINDS = ("controller", "bound")

_REGISTRY: dict[str, BaselineSpec] = {}


def register(name: str, description: str, env_ids=None, kind: str = "controller", *,
             forwards=(), fixed=()):
    """Decorator registering a baseline builder ``builder(env, **options)`` under ``name``.

    Parameters
    ----------
    name : the baseline's name (leaderboard label, ``--controller`` value).
    description : one line for ``vibrogym list``.
    env_ids : the env ids it applies to (default: every env).
    forwards : where a builder with ``**options`` passes them on: callables (their keyword
        parameters with defaults become options) or :data:`DESIGN_MODEL`. Without it, the
        options of a builder with ``**options`` are not checked before the design.
    kind : one of :data:`KINDS` (``"bound"``: an upper bound, not a competitor).
    fixed : option names the builder sets itself (refused as options).

    Returns
    -------
    callable
        The decorator; it returns the builder unchanged.
    """
    check_choice("kind", kind, KINDS)

    def wrap(builder):
        _REGISTRY[name] = BaselineSpec(name, builder, description,
                                       None if env_ids is None else tuple(env_ids),
                                       kind, tuple(forwards), tuple(fixed))
        return builder
    return wrap


def _keyword_defaults(fn, skip_first: bool) -> tuple[dict, bool]:
    """Keyword parameters of ``fn`` that have defaults, and whether it takes ``**kwargs``."""
    params = list(inspect.signature(fn).parameters.values())
    if skip_first and params and params[0].kind != params[0].VAR_KEYWORD:
        params = params[1:]  # the env
    out = {p.name: p.default for p in params
           if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
           and p.default is not p.empty and p.name not in ("self", "cls", "env")}
    return out, any(p.kind == p.VAR_KEYWORD for p in params)


def option_defaults(name: str, env=None) -> dict | None:
    """The options of baseline ``name`` with their defaults.

    Parameters
    ----------
    name : str
        A registered baseline name.
    env : gymnasium.Env, optional
        With it, the design-model options (the builder ``forwards`` :data:`DESIGN_MODEL`)
        are included.

    Returns
    -------
    dict or None
        ``{option: default}``; None when not checkable (the builder takes ``**options`` it
        does not declare).
    """
    spec = _spec(name)
    out, open_ended = _keyword_defaults(spec.builder, skip_first=True)
    if open_ended and not spec.forwards:
        return None
    for target in spec.forwards:
        if target == DESIGN_MODEL:
            if env is not None:
                out.update(env.unwrapped.design_options())
            continue
        out.update(_keyword_defaults(target, skip_first=False)[0])
    for key in spec.fixed:
        out.pop(key, None)
    return out


def check_options(name: str, env, opts: dict) -> None:
    """Raise :class:`~vibrogym.errors.OptionError` naming options that baseline ``name``
    does not take on ``env`` (with close matches and the allowed names)."""
    allowed = option_defaults(name, env)
    if allowed is None:
        return
    unknown = sorted(set(opts) - set(allowed))
    if unknown:
        hint = did_you_mean(unknown[0], allowed, n=2)
        raise OptionError(f"baseline {name!r}: unknown option(s) {unknown}{hint}; it takes "
                          f"{sorted(allowed) or 'no options'}")


def _env_id(env) -> str | None:
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    return getattr(spec, "id", None)


def available(env=None) -> list[str]:
    """Registered baseline names.

    Parameters
    ----------
    env : gymnasium.Env or str, optional
        An env or an env id: only the baselines that apply to it (default: all).

    Returns
    -------
    list of str
        Sorted names.
    """
    _load_builtin()
    env_id = env if isinstance(env, str) or env is None else _env_id(env)
    return sorted(name for name, spec in _REGISTRY.items()
                  if env is None or spec.env_ids is None or env_id in spec.env_ids)


def is_bound(name: str) -> bool:
    """Whether the registered baseline ``name`` is a bound.

    Parameters
    ----------
    name : str
        A baseline name.

    Returns
    -------
    bool
        True for a ``kind="bound"`` baseline; False otherwise and for unknown names.
    """
    _load_builtin()
    spec = _REGISTRY.get(name)
    return spec is not None and spec.is_bound


def describe() -> dict[str, BaselineSpec]:
    """All registered baselines.

    Returns
    -------
    dict of str to BaselineSpec
        Name -> its :class:`BaselineSpec` (builder, description, env ids, kind ...), a copy.
    """
    _load_builtin()
    return dict(_REGISTRY)


def _spec(name: str) -> BaselineSpec:
    """The registered spec of ``name``, or a ParameterError with close matches."""
    _load_builtin()
    if name not in _REGISTRY:
        hint = did_you_mean(name, _REGISTRY, n=3)
        raise ParameterError(f"baseline {name!r} is not one of {sorted(_REGISTRY)}{hint} "
                             f"(a controller of your own: --plugin MODULE, docs/plugins.md)")
    return _REGISTRY[name]


def check(name: str, env, opts: dict | None = None) -> BaselineSpec:
    """Everything :func:`make` checks before designing, without designing.

    Parameters
    ----------
    name : str
        The baseline; must be registered.
    env : gymnasium.Env
        An env instance (not an id); the baseline must apply to it.
    opts : dict, optional
        Options; each must be one the baseline takes on ``env``.

    Returns
    -------
    BaselineSpec
        The registered spec of ``name``.

    Raises
    ------
    ParameterError
        Unknown name (with close matches) or a baseline that does not apply to ``env``.
    OptionError
        An option it does not take (with close matches and the allowed names).
    """
    if isinstance(env, str):
        raise TypeError(f"env must be an env instance, e.g. gymnasium.make({env!r}), not a string")
    spec = _spec(name)
    env_id = _env_id(env)
    if spec.env_ids is not None and env_id not in spec.env_ids:
        raise ParameterError(f"baseline {name!r} applies to {list(spec.env_ids)}, not {env_id!r}")
    check_options(name, env, opts or {})
    return spec


def make(name: str, env, **options) -> BaseController:
    """Design the baseline ``name`` for ``env``.

    Parameters
    ----------
    name : str
        A registered baseline (:func:`available`).
    env : gymnasium.Env
        An env made with ``gymnasium.make`` (the builder reads its unwrapped design
        interface), observing the sensors (bounds excepted).
    **options
        The baseline's options (:func:`option_defaults`).

    Returns
    -------
    BaseController
        The designed controller, fed the measurements in physical units, its actions in the
        env's action space dtype (:func:`physical`).

    Raises
    ------
    ParameterError
        Unknown name (with close matches), a baseline that does not apply to the env, or an
        env not observing its sensors.
    OptionError
        (a ``TypeError``) Options it does not take (:func:`check`).
    """
    spec = check(name, env, options)
    base = env.unwrapped
    if getattr(base, "observation_mode", "sensors") != "sensors" and spec.kind != "bound":
        raise ParameterError(f"baseline {name!r} closes the loop on the sensors: make the env "
                             f"with observation='sensors', not {base.observation_mode!r}")
    extra = sorted(set(getattr(base, "observation_layout", {})) - {"sensors"})
    if extra and spec.kind != "bound":
        raise ParameterError(f"baseline {name!r} reads the measured sensors only: make the env "
                             f"without the learners' extra observation entries {extra} "
                             f"(obs_actions / obs_speed off)")
    return physical(base, spec.builder(base, **options))


class PhysicalObservation(ControllerWrapper):
    """Feeds ``inner`` the observation times ``scale`` (the env's published
    ``observation_scale``): the measurements in the physical units it was designed in; and
    returns ``inner``'s action cast to ``action_dtype`` (the env's action space dtype; None:
    as ``inner`` returns it). ``inner`` computes in float64 throughout: only the returned
    action is rounded."""

    wraps_batches = True

    def __init__(self, inner: BaseController, scale, action_dtype=None):
        super().__init__(inner)
        self.observation_scale = np.asarray(scale, dtype=float)
        self.action_dtype = None if action_dtype is None else np.dtype(action_dtype)

    def act(self, observation):
        action = self.inner.act(np.asarray(observation, dtype=float) * self.observation_scale)
        if self.action_dtype is None:
            return action
        return np.asarray(action).astype(self.action_dtype, copy=False)


def physical(env, controller: BaseController) -> BaseController:
    """``controller`` fed the measurements in physical units.

    Parameters
    ----------
    env : gymnasium.Env
        Its unwrapped ``observation_scale`` (physical units per observation unit) is used.
    controller : BaseController
        Designed in the physical units of the env's design model.

    Returns
    -------
    BaseController
        ``controller`` wrapped in :class:`PhysicalObservation` (its actions cast to the env's
        action space dtype); unchanged for an env without ``observation_scale`` (e.g. a
        plain Gymnasium env).
    """
    base = env.unwrapped
    scale = getattr(base, "observation_scale", None)
    if scale is None:
        return controller
    space = getattr(base, "single_action_space", None)  # a vector env's: one copy's
    if space is None:
        space = base.action_space
    return PhysicalObservation(controller, scale, space.dtype)


class LatestSample(ControllerWrapper):
    """Feeds a controller only the newest ``p`` measurements of a windowed observation."""

    wraps_batches = True

    def __init__(self, inner: BaseController, p: int):
        super().__init__(inner)
        self.p = int(p)

    def act(self, observation):
        return self.inner.act(np.asarray(observation)[..., -self.p:])


def windowed(env, controller: BaseController, n_outputs: int) -> BaseController:
    """Wrap ``controller`` in :class:`LatestSample` when the env observes a window."""
    if env.observation_space.shape[-1] != n_outputs:
        return LatestSample(controller, n_outputs)
    return controller


def load_plugin(module: str) -> None:
    """Import ``module`` (dotted path; it registers its controllers with :func:`register`)
    and record it in ``VIBROGYM_PLUGINS`` so that worker processes import it as well.

    The working directory is searched after the installed packages, as for ``python -m``.
    Call it before the first :func:`~vibrogym.evaluation.runner.run_jobs` of a process: the
    process backend's server process keeps the environment it started with.

    Parameters
    ----------
    module : str
        Dotted module path.

    Raises
    ------
    ParameterError
        The module itself cannot be found; errors raised while importing it (bugs in the
        plugin) propagate unchanged.
    """
    if os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module == exc.name or module.startswith(exc.name + ".")):
            raise  # the plugin imports something that is missing: its own error
        raise ParameterError(f"--plugin {module!r}: no module named {exc.name!r} (a dotted "
                             f"module path importable from the working directory or an "
                             f"installed package, not a file name)") from None
    listed = [m for m in os.environ.get(PLUGINS_ENV, "").split(",") if m]
    if module not in listed:
        os.environ[PLUGINS_ENV] = ",".join([*listed, module])


def _load_entry_points() -> None:
    """Load the ``vibrogym.controllers`` entry points: a module registers on import; a
    builder function is registered under the entry point's name (description: the first
    line of its docstring; ``env_ids``: its ``env_ids`` attribute, if any)."""
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        obj = ep.load()
        if callable(obj) and ep.name not in _REGISTRY:
            doc = (inspect.getdoc(obj) or ep.value).splitlines()[0]
            register(ep.name, doc, getattr(obj, "env_ids", None))(obj)


_LOADED = False


def _load_builtin():
    """Import the built-in baselines, the entry-point plugins and the ``VIBROGYM_PLUGINS``
    modules (once per process)."""
    global _LOADED
    if not _LOADED:
        _LOADED = True
        from vibrogym.baselines import (adaptive, amb, amb_bound, amb_identified,  # noqa: F401
                                        amb_robust, bounds, mpc, robust, structural)

        _load_entry_points()
        for module in os.environ.get(PLUGINS_ENV, "").split(","):
            if module:
                load_plugin(module)
