"""The one registry of vibrogym envs and their declared capabilities (no Gymnasium import).

Every list of env ids outside this module derives from :data:`ENVS`: the Gymnasium
registration (:data:`vibrogym.envs.ENV_IDS`), the ids a suite or task may name
(:data:`vibrogym.evaluation.suites.KNOWN_ENV_IDS`), the envs each baseline applies to
(``env_ids=`` of :func:`vibrogym.baselines.registry.register`, taken from :func:`env_ids`
by family), the benchmarks and the tests. ``tests/test_catalog.py`` walks :data:`ENVS` and
fails when a registered env lacks what a plant must provide (the design interface, its doc
page, its tests, its declared tasks).

Adding a plant is one :class:`EnvEntry` here (see ``docs/contributing.md``). A plant that
should exist only for a while (a test's throwaway plant, a notebook's experiment) is
registered by :func:`temporary`, which undoes everything on exit.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

from vibrogym.errors import ParameterError, check_choice, did_you_mean

__all__ = [
    "ENVS",
    "FAMILIES",
    "EnvEntry",
    "check_env_id",
    "covers",
    "entry",
    "env_ids",
    "id_of",
    "temporary",
]

#: Env families a baseline may apply to: ``"structure"`` (linear structures with piezo
#: actuators, the LQG family), ``"kumar"`` (the inverted-L frame of Kumar et al., the
#: adaptive and pole-placement baselines), ``"amb"`` (active magnetic bearings).
FAMILIES = ("structure", "kumar", "amb")


@dataclass(frozen=True)
class EnvEntry:
    """One registered env and what it declares.

    Attributes
    ----------
    id : the Gymnasium id (``"vibrogym/<Name>-v<k>"``).
    entry_point : ``"module:Class"`` of the single env.
    vector_entry_point : ``"module:Class"`` of the native numpy vector env.
    families : the :data:`FAMILIES` it belongs to (a baseline registered for a family
        applies to every env of it).
    linear : True when the simulated plant is linear time-invariant between events (the
        torch backend and the linear benchmarks run only these).
    doc : the env's page under ``docs/``.
    plant : the package or module of its physics under ``vibrogym.plants``.
    tests : the test files of its env (under ``tests/``).
    tasks : the bundled protocol tasks (``vibrogym/configs/tasks/<name>.yaml``) on it.
    sensor_noise_kwarg : the env's legacy keyword of the sensor noise standard deviation
        (with the plant's unit in the name), kept as an alias of the shared
        ``sensor_noise_std`` of its config (:mod:`vibrogym.envs.config`) and as the name of
        the per-reset scenario option; None (the default) for an env that never had one:
        a new plant uses ``sensor_noise_std`` only. The design interface exposes the value
        as ``design_noise()["sensor_std"]``.
    torch_vector_entry_point : ``"module:Class"`` of the env's own torch vector env
        (``backend="torch"`` of :func:`vibrogym.envs.make_vector_env`, called as
        ``Class(num_envs=..., device=..., **kwargs)``), for an env the generic one cannot run
        (the nonlinear AMB: :class:`~vibrogym.envs.amb_torch.AMBTorchVectorEnv`); None: the
        generic :class:`~vibrogym.envs.torch_backend.TorchVectorEnv` of a linear env.
    """

    id: str
    entry_point: str
    vector_entry_point: str
    families: tuple[str, ...]
    linear: bool
    doc: str
    plant: str
    tests: tuple[str, ...]
    tasks: tuple[str, ...] = ()
    sensor_noise_kwarg: str | None = None
    torch_vector_entry_point: str | None = None

    @property
    def name(self) -> str:
        """The id without namespace and version (``"InvertedL"``)."""
        return self.id.split("/")[-1].rsplit("-v", 1)[0]


ENVS: tuple[EnvEntry, ...] = (
    EnvEntry(
        id="vibrogym/InvertedL-v1",
        entry_point="vibrogym.envs.inverted_l:InvertedLEnv",
        vector_entry_point="vibrogym.envs.inverted_l:InvertedLVectorEnv",
        families=("structure", "kumar"),
        linear=True,
        sensor_noise_kwarg="sensor_noise_v",
        doc="docs/inverted_l.md",
        plant="vibrogym.plants.inverted_l",
        tests=("tests/test_inverted_l_env.py", "tests/test_inverted_l_design.py"),
        tasks=("inverted_l_impulse", "inverted_l_payload"),
    ),
    EnvEntry(
        id="vibrogym/ViscoelasticBeam-v1",
        entry_point="vibrogym.envs.beam:ViscoelasticBeamEnv",
        vector_entry_point="vibrogym.envs.beam:ViscoelasticBeamVectorEnv",
        families=("structure",),
        linear=True,
        sensor_noise_kwarg="sensor_noise",
        doc="docs/beam.md",
        plant="vibrogym.plants.beam",
        tests=("tests/test_beam_env.py",),
        tasks=("beam_impulse",),
    ),
    EnvEntry(
        id="vibrogym/AMBSpindle-v1",
        entry_point="vibrogym.envs.amb:AMBSpindleEnv",
        vector_entry_point="vibrogym.envs.amb:AMBSpindleVectorEnv",
        families=("amb",),
        linear=False,
        sensor_noise_kwarg="sensor_noise_m",
        doc="docs/amb.md",
        plant="vibrogym.plants.amb",
        tests=("tests/test_amb_env.py",),
        tasks=("amb_unbalance",),
        torch_vector_entry_point="vibrogym.envs.amb_torch:AMBTorchVectorEnv",
    ),
)

_BY_ID = {e.id: e for e in ENVS}
#: Entries registered for a while by :func:`temporary` (never part of :data:`ENVS`).
_TEMPORARY: dict[str, EnvEntry] = {}


@contextlib.contextmanager
def temporary(new: EnvEntry):
    """Register the env ``new`` inside a ``with`` block, and nothing of it after.

    While the block runs, the id is registered with Gymnasium (its entry points as given,
    ``max_episode_steps=None``: the env truncates itself), :func:`entry` and :func:`env_ids`
    know it, and the baselines registered for one of its ``families`` apply to it
    (:func:`covers`). The native vector env is its ``vector_entry_point`` itself (no
    ``backend="torch"``). On exit, also after an error, all of it is undone. No file is
    written: the entry points may name a module of a temporary directory on ``sys.path``.

    Raises
    ------
    ParameterError
        The id is already registered (with vibrogym or Gymnasium), or a family is unknown.
    """
    import gymnasium as gym

    for family in new.families:
        check_choice("family", family, FAMILIES)
    if new.id in _BY_ID or new.id in _TEMPORARY or new.id in gym.registry:
        raise ParameterError(f"env id {new.id!r} is already registered")
    _TEMPORARY[new.id] = new
    try:
        gym.register(
            id=new.id,
            entry_point=new.entry_point,
            vector_entry_point=new.vector_entry_point,
            max_episode_steps=None,
        )
        yield new
    finally:
        _TEMPORARY.pop(new.id, None)
        gym.registry.pop(new.id, None)


def covers(ids, env_id: str | None) -> bool:
    """Whether the env-id list ``ids`` (a baseline's ``env_ids``, taken from
    :func:`env_ids` when its module was imported) covers ``env_id``: it names it, or
    ``env_id`` is a :func:`temporary` entry and ``ids`` are exactly the registered envs of
    one of its families (an env without an id, None, is covered by none)."""
    if env_id is None:
        return False
    if env_id in ids:
        return True
    new = _TEMPORARY.get(env_id)
    if new is None:
        return False
    return any(set(ids) == {e.id for e in ENVS if f in e.families} for f in new.families)


def entry(env_id: str) -> EnvEntry:
    """The registry entry of one env.

    Parameters
    ----------
    env_id : str
        A registered id.

    Returns
    -------
    EnvEntry

    Raises
    ------
    ParameterError
        ``env_id`` is not registered (the message lists the registered ids).
    """
    known = {**_BY_ID, **_TEMPORARY}
    return known[check_choice("env_id", env_id, tuple(known))]


def id_of(name: str) -> str:
    """The registered id of the env called ``name`` (:attr:`EnvEntry.name`: the id without
    namespace and version, ``"ViscoelasticBeam"`` -> ``"vibrogym/ViscoelasticBeam-v1"``).

    Code outside this module that studies one env names it so: its version lives here
    alone, and bumping it (``-v2``) changes no other file (``tests/test_import_graph.py``
    refuses env-id literals elsewhere).

    Raises
    ------
    ParameterError
        No registered env has that name (the message lists the names).
    """
    names = {e.name: e.id for e in ENVS}
    return names[check_choice("env name", name, tuple(names))]


def env_ids(family: str | None = None, *, linear: bool | None = None) -> tuple[str, ...]:
    """Registered env ids, in registry order (then the :func:`temporary` ones).

    Parameters
    ----------
    family : str, optional
        One of :data:`FAMILIES`: only its envs (default: every env).
    linear : bool, optional
        Only the linear (True) or nonlinear (False) envs (default: both).

    Returns
    -------
    tuple of str

    Raises
    ------
    ParameterError
        ``family`` is not one of :data:`FAMILIES`.
    """
    if family is not None:
        check_choice("family", family, FAMILIES)
    return tuple(
        e.id
        for e in (*ENVS, *_TEMPORARY.values())
        if (family is None or family in e.families) and (linear is None or e.linear == linear)
    )


def check_env_id(env_id, field: str = "env id") -> str:
    """``env_id`` if Gymnasium knows it under a plain id, else :class:`ParameterError`.

    Every env id read from data (a store row, a suite, a task, an agent) passes here before
    it reaches ``gymnasium.make``. A plain id is one of :data:`ENVS` or one that a plugin
    imported in this process (``--plugin``) registered. Gymnasium's ``module:Name`` form,
    which makes ``gymnasium.make`` import ``module``, is refused whatever follows the colon,
    so a file can never choose a module to import.
    """
    import gymnasium as gym

    import vibrogym.envs  # noqa: F401  (registers the envs)

    if not isinstance(env_id, str):
        raise ParameterError(f"{field} = {env_id!r} is not a string")
    if ":" in env_id:
        raise ParameterError(
            f"{field} = {env_id!r}: the 'module:Name' form is refused (it "
            f"would import a module named by data); give a registered id "
            f"such as {ENVS[0].id!r}"
        )
    if env_id not in gym.registry:
        ours = [e.id for e in ENVS]
        hint = did_you_mean(env_id, ours, n=3, cutoff=0.4) or f"; known: {', '.join(ours)}"
        raise ParameterError(f"{field} = {env_id!r} is not a registered env{hint}")
    return env_id
