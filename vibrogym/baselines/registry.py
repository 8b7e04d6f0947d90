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

Official boards are reproducible from the package alone: :func:`available` (what a suite's
or task's ``"*"`` stands for) lists the built-in baselines and only the plugin controllers
*named* in this process: by :func:`load_plugin` (``--plugin MODULE``), by :func:`select`
(``--controller NAME``) or registered by the running code itself; a controller merely
installed (an entry point) or inherited (``VIBROGYM_PLUGINS``) stays out
(``available(installed=True)`` lists it too) though every command can still design it by
name. Each plugin controller records where it came from (:func:`provenance`: the
distribution or module and its version), which :func:`vibrogym.evaluation.suites.expand`
puts in its jobs (so the store and the pages say which plugins produced a board). A plugin
may not take a built-in baseline's name (:class:`PluginError`).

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

import contextlib
import functools
import hashlib
import importlib
import importlib.metadata
import inspect
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Callable

import numpy as np

from vibrogym.baselines.base import BaseController, ControllerWrapper
from vibrogym.envs import catalog
from vibrogym.errors import OptionError, ParameterError, check_choice, did_you_mean

#: Entry-point group whose entries (a module, or a builder function) add controllers.
ENTRY_POINT_GROUP = "vibrogym.controllers"
#: Environment variable listing ``--plugin`` modules (comma-separated) for worker processes.
PLUGINS_ENV = "VIBROGYM_PLUGINS"
#: In ``forwards``: the builder passes its remaining options to ``env.design_model``.
DESIGN_MODEL = "design_model"
#: In ``forwards``: the builder takes a ``<name>_range`` option per range of the env's
#: :class:`~vibrogym.envs.contracts.DesignPrior` (``env.design_prior()``).
DESIGN_PRIOR = "design_prior"


@dataclass(frozen=True)
class BaselineSpec:
    """One registered baseline: its builder ``builder(env_unwrapped, **options)``, a one-line
    description, the env ids it applies to (``None``: every env), and where a builder with
    ``**options`` forwards them (``forwards``: callables whose keyword parameters with
    defaults are options too, :data:`DESIGN_MODEL` or :data:`DESIGN_PRIOR`; ``fixed``:
    names the builder sets itself)."""

    name: str
    builder: Callable
    description: str
    env_ids: tuple[str, ...] | None = None
    kind: str = "controller"
    forwards: tuple = ()
    fixed: tuple[str, ...] = ()
    #: How it was registered: one of :data:`ORIGINS`.
    origin: str = "builtin"
    #: The plugin module it came from (None for a built-in baseline).
    module: str | None = None
    #: ``{"name": distribution or module, "version": ...}`` of a plugin (None: built-in).
    plugin: dict | None = field(default=None, compare=False)

    @property
    def is_bound(self) -> bool:
        """An upper bound (privileged information), not a competitor."""
        return self.kind == "bound"


#: Values of :attr:`BaselineSpec.kind`.
KINDS = ("controller", "bound")
#: Values of :attr:`BaselineSpec.origin`: part of the package; a ``--plugin`` /
#: :func:`load_plugin` module; an installed entry point; a ``VIBROGYM_PLUGINS`` module
#: imported on start; a :func:`register` call of the running code (a script, a test).
ORIGINS = ("builtin", "command", "entry_point", "environment", "code")
#: Origins whose controllers are on the boards without being named (:func:`available`).
_NAMED_ORIGINS = ("builtin", "command", "code")

_REGISTRY: dict[str, BaselineSpec] = {}
#: The plugin being imported: ``(origin, module, provenance or None)``, innermost last.
_LOADING: list[tuple[str, str, dict | None]] = []
#: Plugin modules and controller names named in this process (:func:`load_plugin`,
#: :func:`select`).
_SELECTED_MODULES: set[str] = set()
_SELECTED_NAMES: set[str] = set()


class PluginError(ParameterError):
    """A plugin that may not register what it registers (a built-in baseline's name)."""


def register(
    name: str, description: str, env_ids=None, kind: str = "controller", *, forwards=(), fixed=()
):
    """Decorator registering a baseline builder ``builder(env, **options)`` under ``name``.

    Parameters
    ----------
    name : the baseline's name (leaderboard label, ``--controller`` value).
    description : one line for ``vibrogym list``.
    env_ids : the env ids it applies to (default: every env).
    forwards : where a builder with ``**options`` passes them on: callables (their keyword
        parameters with defaults become options), :data:`DESIGN_MODEL` or
        :data:`DESIGN_PRIOR`. Without it, the options of a builder with ``**options`` are
        not checked before the design.
    kind : one of :data:`KINDS` (``"bound"``: an upper bound, not a competitor).
    fixed : option names the builder sets itself (refused as options).

    Returns
    -------
    callable
        The decorator; it returns the builder unchanged.
    """
    check_choice("kind", kind, KINDS)

    def wrap(builder):
        module = getattr(builder, "__module__", None) or ""
        if module.split(".")[0] == "vibrogym":
            origin, plugin_module, plugin = "builtin", None, None
        else:
            _import_builtin()  # a plugin never registers before the baselines it may not shadow
            origin, plugin_module, plugin = _LOADING[-1] if _LOADING else ("code", module, None)
            held = _REGISTRY.get(name)
            if held is not None and held.origin == "builtin":
                raise PluginError(
                    f"plugin {(plugin or {}).get('name', plugin_module)!r} "
                    f"registers {name!r}, the name of a built-in baseline: "
                    f"register it under another name"
                )
            plugin = plugin or provenance_of_module(plugin_module)
        _REGISTRY[name] = BaselineSpec(
            name,
            builder,
            description,
            None if env_ids is None else tuple(env_ids),
            kind,
            tuple(forwards),
            tuple(fixed),
            origin,
            plugin_module,
            plugin,
        )
        return builder

    return wrap


@functools.lru_cache(maxsize=1)
def _distributions_of_modules() -> Mapping[str, list[str]]:
    """Top-level module -> names of the installed distributions that provide it."""
    try:
        return importlib.metadata.packages_distributions()
    except Exception:  # a broken installation must not stop the registry
        return {}


def provenance_of_module(module: str) -> dict:
    """``{"name", "version"}`` of a plugin module: its installed distribution's name and
    version where one provides it, else the module's name with its ``__version__``, else
    ``"unversioned, sha256 <12 hex digits of its source file>"`` (so an edited local
    plugin is told apart), else ``"unknown"``."""
    top = module.split(".")[0]
    for dist in _distributions_of_modules().get(top, ()):
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            return {"name": dist, "version": importlib.metadata.version(dist)}
    mod = sys.modules.get(module) or sys.modules.get(top)
    version = getattr(mod, "__version__", None)
    if isinstance(version, str) and version:
        return {"name": module, "version": version}
    source = getattr(mod, "__file__", None)
    if source and Path(source).is_file():
        digest = hashlib.sha256(Path(source).read_bytes()).hexdigest()[:12]
        return {"name": module, "version": f"unversioned, sha256 {digest}"}
    return {"name": module, "version": "unknown"}


def provenance(name: str) -> dict | None:
    """Where the registered controller ``name`` came from: ``{"name": distribution or
    module, "version": ...}`` for a plugin's (:func:`provenance_of_module`), None for a
    built-in baseline or an unknown name."""
    _load_builtin()
    spec = _REGISTRY.get(name)
    return None if spec is None or spec.origin == "builtin" else dict(spec.plugin or {})


def select(name: str) -> None:
    """Put the registered controller ``name`` on the boards of this process
    (``--controller NAME``): :func:`available` then lists it (where it applies) though it
    was only installed; a :class:`~vibrogym.errors.ParameterError` with close matches for an
    unknown name."""
    _spec(name)
    _SELECTED_NAMES.add(name)


def on_boards(spec: BaselineSpec) -> bool:
    """Whether ``spec`` joins a board's ``"*"``: built-in, or named in this process
    (see the module docstring)."""
    return (
        spec.origin in _NAMED_ORIGINS
        or spec.module in _SELECTED_MODULES
        or spec.name in _SELECTED_NAMES
    )


def _keyword_defaults(fn, skip_first: bool) -> tuple[dict, bool]:
    """Keyword parameters of ``fn`` that have defaults, and whether it takes ``**kwargs``."""
    params = list(inspect.signature(fn).parameters.values())
    if skip_first and params and params[0].kind != params[0].VAR_KEYWORD:
        params = params[1:]  # the env
    out = {
        p.name: p.default
        for p in params
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        and p.default is not p.empty
        and p.name not in ("self", "cls", "env")
    }
    return out, any(p.kind == p.VAR_KEYWORD for p in params)


def option_defaults(name: str, env=None) -> dict | None:
    """The options of baseline ``name`` with their defaults.

    Parameters
    ----------
    name : str
        A registered baseline name.
    env : gymnasium.Env, optional
        With it, the design-model options (the builder ``forwards`` :data:`DESIGN_MODEL`)
        and the design prior's ``<name>_range`` options (:data:`DESIGN_PRIOR`) are
        included.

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
        elif target == DESIGN_PRIOR:
            prior = None if env is None else env.unwrapped.design_prior()
            if prior is not None:
                out.update(prior.range_options)
        else:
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
        raise OptionError(
            f"baseline {name!r}: unknown option(s) {unknown}{hint}; it takes "
            f"{sorted(allowed) or 'no options'}"
        )


def _env_id(env) -> str | None:
    spec = getattr(env, "spec", None) or getattr(getattr(env, "unwrapped", None), "spec", None)
    return getattr(spec, "id", None)


def available(env=None, *, installed: bool = False) -> list[str]:
    """Registered baseline names: what a board's ``"*"`` stands for.

    Parameters
    ----------
    env : gymnasium.Env or str, optional
        An env or an env id: only the baselines that apply to it (default: all).
    installed : bool
        Also the plugin controllers that are only installed (entry points) or inherited
        (``VIBROGYM_PLUGINS``) and were not named in this process (:func:`on_boards`);
        by default those stay out, so what a bundled board plays never depends on what
        is installed.

    Returns
    -------
    list of str
        Sorted names.
    """
    _load_builtin()
    env_id = env if isinstance(env, str) or env is None else _env_id(env)
    return sorted(
        name
        for name, spec in _REGISTRY.items()
        if (env is None or spec.env_ids is None or catalog.covers(spec.env_ids, env_id))
        and (installed or on_boards(spec))
    )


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
        raise ParameterError(
            f"baseline {name!r} is not one of {sorted(_REGISTRY)}{hint} "
            f"(a controller of your own: --plugin MODULE, docs/plugins.md)"
        )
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
    if spec.env_ids is not None and not catalog.covers(spec.env_ids, env_id):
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
        raise ParameterError(
            f"baseline {name!r} closes the loop on the sensors: make the env "
            f"with observation='sensors', not {base.observation_mode!r}"
        )
    extra = sorted(set(getattr(base, "observation_layout", {})) - {"sensors"})
    if extra and spec.kind != "bound":
        raise ParameterError(
            f"baseline {name!r} reads the measured sensors only: make the env "
            f"without the learners' extra observation entries {extra} "
            f"(obs_actions / obs_speed off)"
        )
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
        return self.inner.act(np.asarray(observation)[..., -self.p :])


def windowed(env, controller: BaseController, n_outputs: int) -> BaseController:
    """Wrap ``controller`` in :class:`LatestSample` when the env observes a window."""
    if env.observation_space.shape[-1] != n_outputs:
        return LatestSample(controller, n_outputs)
    return controller


def load_plugin(module: str, *, named: bool = True) -> None:
    """Import ``module`` (dotted path; it registers its controllers with :func:`register`)
    and record it in ``VIBROGYM_PLUGINS`` so that worker processes import it as well.

    The working directory is searched after the installed packages, as for ``python -m``.
    Call it before the first :func:`~vibrogym.evaluation.runner.run_jobs` of a process: the
    process backend's server process keeps the environment it started with.

    Parameters
    ----------
    module : str
        Dotted module path.
    named : bool
        The module was named (``--plugin``, or this call in your code): its controllers
        join the boards' ``"*"``. False for the ``VIBROGYM_PLUGINS`` modules a process
        imports on start (a worker, an inherited environment).

    Raises
    ------
    ParameterError
        The module itself cannot be found; errors raised while importing it (bugs in the
        plugin) propagate unchanged.
    """
    if os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())
    if named:
        _SELECTED_MODULES.add(module)
    _LOADING.append(("command" if named else "environment", module, None))
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module == exc.name or module.startswith(exc.name + ".")):
            raise  # the plugin imports something that is missing: its own error
        raise ParameterError(
            f"--plugin {module!r}: no module named {exc.name!r} (a dotted "
            f"module path importable from the working directory or an "
            f"installed package, not a file name)"
        ) from None
    finally:
        _LOADING.pop()
    listed = [m for m in os.environ.get(PLUGINS_ENV, "").split(",") if m]
    if module not in listed:
        os.environ[PLUGINS_ENV] = ",".join([*listed, module])


def _entry_point_provenance(ep) -> dict:
    """``{"name", "version"}`` of the distribution that advertises ``ep``."""
    dist = getattr(ep, "dist", None)
    if dist is not None:
        with contextlib.suppress(Exception):
            return {"name": dist.metadata["Name"] or dist.name, "version": dist.version}
    return provenance_of_module(ep.module)


def _load_entry_points() -> None:
    """Load the ``vibrogym.controllers`` entry points: a module registers on import; a
    builder function is registered under the entry point's name (description: the first
    line of its docstring; ``env_ids``: its ``env_ids`` attribute, if any). Their
    controllers are installed, not named (:func:`available` leaves them out)."""
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        _LOADING.append(("entry_point", ep.module, _entry_point_provenance(ep)))
        try:
            obj = ep.load()
            if callable(obj) and (
                ep.name not in _REGISTRY or _REGISTRY[ep.name].origin == "builtin"
            ):
                doc = (inspect.getdoc(obj) or ep.value).splitlines()[0]
                register(ep.name, doc, getattr(obj, "env_ids", None))(obj)
        finally:
            _LOADING.pop()


_LOADED = False
_BUILTIN_IMPORTED = False


def _import_builtin():
    """Import the built-in baselines (once per process)."""
    global _BUILTIN_IMPORTED
    if not _BUILTIN_IMPORTED:
        _BUILTIN_IMPORTED = True
        from vibrogym.baselines import (  # noqa: F401  (imported to register their baselines)
            adaptive,
            amb,
            amb_bound,
            amb_identified,
            amb_robust,
            bounds,
            mpc,
            robust,
            structural,
        )


def _load_builtin():
    """Import the built-in baselines, the entry-point plugins and the ``VIBROGYM_PLUGINS``
    modules (once per process)."""
    global _LOADED
    if not _LOADED:
        _LOADED = True
        _import_builtin()
        _load_entry_points()
        for module in os.environ.get(PLUGINS_ENV, "").split(","):
            if module:
                load_plugin(module, named=False)
