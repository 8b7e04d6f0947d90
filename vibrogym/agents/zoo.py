"""Import agents trained elsewhere: an rl-baselines3-zoo run, or any SB3 ``model.zip``.

An rl-zoo3 run (``python -m rl_zoo3.train --algo ALGO --env ID ...``) leaves this layout
under ``<log folder>/<algo>/<env name>_<run id>/`` (``exp_manager.py``: ``save_path`` and
``params_path``; the env name is the id with ``/`` replaced by ``-``)::

    <env name>.zip            the final model (SB3's archive: pickled entries)
    best_model.zip            the best evaluation's model (only with evaluations)
    rl_model_<n>_steps.zip    checkpoints (only with --save-freq)
    <env name>/args.yml       the command-line arguments (algo, env, env_kwargs, seed ...)
    <env name>/config.yml     the hyper-parameters it trained with (env_kwargs, normalize ...)
    <env name>/vecnormalize.pkl   the VecNormalize statistics (a pickle; only if normalised)

Both YAML files are written with ``yaml.dump`` of an ``OrderedDict``, so they carry the tag
``!!python/object/apply:collections.OrderedDict``: they are read by a safe loader that
builds a plain dict from that one tag and refuses every other Python tag (nothing is
imported or called). The env keyword arguments are the zoo's: ``config.yml``'s
``env_kwargs`` when it has them (the zoo writes the command line's there when both are
given), else ``args.yml``'s.

The model and the normalisation are pickles, whose loading runs whatever code their author
put in them: :func:`import_sb3` and :func:`import_zoo_run` need ``trust=True`` (the CLI's
``--trust-agent``), and write the safe format (:mod:`vibrogym.agents.saved_agent`) so that
the agent loads without any unpickling afterwards.

**Observation scaling.** Every vibrogym env id from version 1 on divides its observations
by the declared scales (:data:`vibrogym.envs.observation.SCALED_SINCE_VERSION`), so an
agent trained on ``vibrogym/InvertedL-v1`` saw scaled observations and is written with
``"observation_scaled": true``. Without that flag a vibrogym agent counts as trained before
the scaling, and the controller multiplies each observation by ``observation_scale`` (8 V
on the structures): the cause of the silent x8 of issue 30 (a hand-written ``agent.json``
without the flag scored -0.991 instead of -1.116). An id that is not a registered vibrogym
env, or an older version, is refused: then it cannot be told what the agent saw.
"""

from __future__ import annotations

import dataclasses
import json
import pickle
from pathlib import Path
from typing import Any

import yaml

from vibrogym.agents.saved_agent import (
    CONFIG_FILE,
    MAX_AGENT_FILE_BYTES,
    NORM_FILE,
    AgentFormatError,
    ObsNormalization,
    SavedAgent,
    UntrustedAgentError,
    _jsonable,
    _write_safe,
    new_agent_meta,
)
from vibrogym.agents.submission import check_name, default_name
from vibrogym.errors import ParameterError

__all__ = [
    "ZOO_ALGOS",
    "ZooRun",
    "import_sb3",
    "import_zoo_run",
    "read_zoo_run",
    "observation_scaled_for",
]

#: rl-zoo3 algorithm names vibrogym can rebuild -> vibrogym's names.
ZOO_ALGOS = {"ppo": "ppo", "sac": "sac", "td3": "td3", "ppo_lstm": "recurrent_ppo"}
#: Which model of a run ``--zoo-model`` picks -> its file (``{env}``: the run's env name).
ZOO_MODELS = {"final": "{env}.zip", "best": "best_model.zip"}
#: Hyper-parameters that change what the agent observes or does in ways the safe format
#: does not record (the zoo applies them as Python wrappers): refused.
UNSUPPORTED_HYPERPARAMS = ("env_wrapper", "vec_env_wrapper", "frame_stack")
#: The zoo's YAML tag of an ``OrderedDict`` (the only Python tag read).
_ORDERED_DICT_TAG = "tag:yaml.org,2002:python/object/apply:collections.OrderedDict"
#: SB3 ``load`` replacements for the pickled training schedules (not needed to act; a
#: schedule pickled by another Python may not unpickle), as rl-zoo3's ``enjoy`` does.
_CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}


def _ordered_dict(loader, node) -> dict:
    """rl-zoo3's ``!!python/object/apply:collections.OrderedDict [[[key, value], ...]]``
    as a plain dict (nothing imported or called)."""
    if not isinstance(node, yaml.SequenceNode) or len(node.value) != 1:
        raise yaml.constructor.ConstructorError(
            None, None, "an OrderedDict that is not one list of [key, value] pairs", node.start_mark
        )
    pairs = loader.construct_sequence(node.value[0], deep=True)
    if not all(
        isinstance(p, list)
        and len(p) == 2
        and isinstance(p[0], (str, int, float, bool, type(None)))
        for p in pairs
    ):
        raise yaml.constructor.ConstructorError(
            None,
            None,
            "an OrderedDict entry that is not a [key, value] pair with a scalar key",
            node.start_mark,
        )
    return dict(pairs)


def _read_zoo_yaml(path: Path) -> dict:
    from vibrogym.safe_yaml import YAMLInputError, load_yaml

    try:
        data = load_yaml(path, constructors={_ORDERED_DICT_TAG: _ordered_dict})
    except YAMLInputError as exc:
        raise AgentFormatError(
            f"{str(path)!r}: {exc} (only plain YAML and the zoo's OrderedDict tag are read)"
        ) from None
    if not isinstance(data, dict):
        raise AgentFormatError(f"{str(path)!r} is not a YAML mapping")
    return data


def observation_scaled_for(env_id: str) -> bool:
    """Whether an agent trained on ``env_id`` saw scaled observations (see the module
    docstring): True for every registered vibrogym id of version
    :data:`~vibrogym.envs.observation.SCALED_SINCE_VERSION` or later; anything else raises
    :class:`~vibrogym.agents.saved_agent.AgentFormatError` (it cannot be told)."""
    import gymnasium as gym

    from vibrogym.envs.catalog import check_env_id
    from vibrogym.envs.observation import SCALED_SINCE_VERSION

    why = "so it cannot be told whether the agent saw scaled observations"
    try:
        check_env_id(env_id, field="env")
    except ParameterError as exc:
        raise AgentFormatError(f"{exc}, {why}") from None
    if not env_id.startswith("vibrogym/"):
        raise AgentFormatError(f"env {env_id!r} is not a vibrogym env, {why}")
    version = gym.spec(env_id).version
    if version is None or version < SCALED_SINCE_VERSION:
        raise AgentFormatError(
            f"env {env_id!r} has version {version}, before the scaled "
            f"observations of v{SCALED_SINCE_VERSION}, {why}"
        )
    return True


@dataclasses.dataclass(frozen=True)
class ZooRun:
    """What an rl-zoo3 run directory says about its agent (:func:`read_zoo_run`).

    Attributes
    ----------
    path : the run directory (``<log folder>/<algo>/<env name>_<id>``).
    algo : vibrogym's name of the algorithm (:data:`ZOO_ALGOS`).
    env_id, env_kwargs : the env it trained on and its keyword arguments.
    seed : the training seed (``args.yml``), or None.
    hyperparams : ``config.yml`` as plain data.
    model : the model archive to convert.
    vecnormalize : the normalisation pickle, or None (not normalised).
    """

    path: Path
    algo: str
    env_id: str
    env_kwargs: dict[str, Any]
    seed: int | None
    hyperparams: dict[str, Any]
    model: Path
    vecnormalize: Path | None


def _params_dir(run: Path) -> tuple[Path, Path]:
    """``(run dir, params dir)`` of a zoo run given either of them."""
    if (run / "args.yml").is_file():
        return run.parent, run
    found = sorted(p.parent for p in run.glob("*/args.yml"))
    if len(found) != 1:
        what = "no" if not found else f"{len(found)}"
        raise AgentFormatError(
            f"{str(run)!r} is not an rl-zoo3 run directory: {what} <env name>/args.yml "
            f"inside (expected <log folder>/<algo>/<env name>_<id>, as rl_zoo3.train writes)"
        )
    return run, found[0]


def read_zoo_run(path: str | Path, model: str = "final") -> ZooRun:
    """Read an rl-zoo3 run directory (the layout of the module docstring; nothing unpickled).

    Parameters
    ----------
    path : the run directory, or its ``<env name>/`` sub-directory.
    model : which archive, one of :data:`ZOO_MODELS` (``"final"``: ``<env name>.zip``;
        ``"best"``: ``best_model.zip``, whose normalisation is the run's final
        ``vecnormalize.pkl`` all the same, as rl-zoo3 plays it).

    Raises
    ------
    AgentFormatError
        Not such a directory, an algorithm or hyper-parameter vibrogym cannot replay
        (:data:`UNSUPPORTED_HYPERPARAMS`), a missing model or normalisation file.
    """
    from vibrogym.errors import check_choice

    p = Path(path)
    if not p.is_dir():
        raise AgentFormatError(
            f"{str(p)!r} is not an rl-zoo3 run directory: it "
            f"{'is a file' if p.exists() else 'does not exist'}"
        )
    model = check_choice("--zoo-model", model, tuple(ZOO_MODELS))
    run, params = _params_dir(p)
    args = _read_zoo_yaml(params / "args.yml")
    config = _read_zoo_yaml(params / CONFIG_FILE) if (params / CONFIG_FILE).is_file() else {}
    zoo_algo = args.get("algo")
    if zoo_algo not in ZOO_ALGOS:
        raise AgentFormatError(
            f"{str(params / 'args.yml')!r}: algo {zoo_algo!r} is not one of "
            f"{sorted(ZOO_ALGOS)} (the zoo algorithms vibrogym rebuilds)"
        )
    env_id = args.get("env")
    if not isinstance(env_id, str):
        raise AgentFormatError(f"{str(params / 'args.yml')!r} has no env id (env: {env_id!r})")
    bad = sorted(k for k in UNSUPPORTED_HYPERPARAMS if config.get(k))
    if bad:
        raise AgentFormatError(
            f"{str(params / CONFIG_FILE)!r}: the agent trained through "
            f"{bad} (Python wrappers the safe format cannot replay)"
        )
    env_kwargs = config["env_kwargs"] if "env_kwargs" in config else args.get("env_kwargs")
    env_kwargs = {} if env_kwargs is None else env_kwargs
    if not isinstance(env_kwargs, dict) or not all(isinstance(k, str) for k in env_kwargs):
        raise AgentFormatError(f"{str(params)!r}: env_kwargs = {env_kwargs!r} is not a mapping")
    archive = run / ZOO_MODELS[model].format(env=params.name)
    if not archive.is_file():
        raise AgentFormatError(
            f"{str(run)!r} has no {archive.name} (--zoo-model {model}; "
            f"the run may not have finished)"
        )
    norm = params / "vecnormalize.pkl"
    if config.get("normalize") and not norm.is_file():
        raise AgentFormatError(
            f"{str(params / CONFIG_FILE)!r} says normalize = "
            f"{config['normalize']!r} but {norm.name} is missing"
        )
    seed = args.get("seed")
    return ZooRun(
        run,
        ZOO_ALGOS[zoo_algo],
        env_id,
        dict(env_kwargs),
        seed if isinstance(seed, int) and not isinstance(seed, bool) else None,
        config,
        archive,
        norm if config.get("normalize") else None,
    )


def _trust_message(files) -> str:
    names = " and ".join(repr(str(f)) for f in files)
    return (
        f"{names} {'are pickles' if len(files) > 1 else 'is a pickle'} (SB3's model "
        f"archive, VecNormalize statistics): unpickling runs any code its author put in "
        f"it. Convert only what you trust: --trust-agent (trust=True in the API)"
    )


def _load_vec_normalize(path: Path, obs_shape) -> ObsNormalization:
    """The statistics of a pickled ``VecNormalize`` (``VecNormalize.save``), checked; read
    bounded (:func:`vibrogym.untrusted.read_bytes`) before it is unpickled."""
    from vibrogym.untrusted import UntrustedFileError, read_bytes

    try:
        data = read_bytes(path, max_bytes=MAX_AGENT_FILE_BYTES, what="VecNormalize pickle")
    except UntrustedFileError as exc:
        raise AgentFormatError(str(exc)) from None
    try:
        vn = pickle.loads(data)  # noqa: S301 (trusted by the caller's opt-in)
        norm = ObsNormalization.from_vec_normalize(vn)
    except Exception as exc:  # noqa: BLE001  (any failure to read the file is the file's)
        raise AgentFormatError(
            f"{str(path)!r} is not a readable VecNormalize pickle ({type(exc).__name__}: {exc})"
        ) from exc
    if norm.norm_obs and norm.obs_mean.shape != tuple(obs_shape):
        raise AgentFormatError(
            f"{str(path)!r}: normalisation of observations "
            f"{norm.obs_mean.shape}, the model observes {tuple(obs_shape)}"
        )
    return norm


def _policy_alias(algo: str, policy) -> str:
    """The name under which ``algo``'s ``policy_aliases`` list the class of ``policy``."""
    from vibrogym.agents.train import algo_class

    aliases = algo_class(algo).policy_aliases
    for alias, cls in aliases.items():
        if type(policy) is cls:
            return alias
    raise AgentFormatError(
        f"policy class {type(policy).__name__} is not one of {algo}'s "
        f"{sorted(aliases)} (custom policies cannot be rebuilt safely)"
    )


def import_sb3(
    model: str | Path,
    output: str | Path,
    *,
    algo: str,
    env_id: str,
    env_kwargs: dict | None = None,
    vecnormalize: str | Path | None = None,
    trust: bool = False,
    name: str | None = None,
    seed: int | None = None,
    config: dict | None = None,
    source: dict | None = None,
) -> SavedAgent:
    """Write an SB3 model archive (and its ``VecNormalize`` pickle) as a safe-format agent.

    Parameters
    ----------
    model : the SB3 ``.zip`` (``model.save``).
    output : the agent directory to create (it must not exist, or be empty).
    algo : vibrogym's algorithm name (``ppo``, ``sac``, ``td3``, ``recurrent_ppo``).
    env_id, env_kwargs : the vibrogym env (and keyword arguments) it trained on; the
        observation scaling follows from the id (:func:`observation_scaled_for`).
    vecnormalize : the ``VecNormalize.save`` pickle it trained with (None: none).
    trust : required: both files are pickles (:class:`UntrustedAgentError` otherwise).
    name : the submission name, the agent's board row
        (:func:`vibrogym.agents.submission.check_name`: never a bundled family's); None:
        :func:`~vibrogym.agents.submission.default_name` of the algorithm, env and steps
        (``ppo-vibrogym-InvertedL-v1-100000``).
    seed : the training seed recorded in ``agent.json`` (None: unknown).
    config : the hyper-parameters to keep as ``config.yml`` (plain data).
    source : where it came from, kept in ``agent.json["source"]``.

    Returns
    -------
    SavedAgent
        The written agent; its controller acts like the SB3 model fed the normalised
        observations it trained on (the same tensors in the same architecture).
    """
    import gymnasium as gym

    from vibrogym.agents.hyperparams import ALGOS
    from vibrogym.agents.train import algo_class
    from vibrogym.errors import VibrogymError, check_choice

    algo = check_choice("algo", algo, tuple(ALGOS))
    model, out = Path(model), Path(output)
    from vibrogym.untrusted import UntrustedFileError, regular_file

    files = [model] + ([Path(vecnormalize)] if vecnormalize is not None else [])
    for f in files:
        try:
            regular_file(f, max_bytes=MAX_AGENT_FILE_BYTES, what="file to convert")
        except UntrustedFileError as exc:
            raise AgentFormatError(str(exc)) from None
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ParameterError(
            f"output {str(out)!r} exists and is not an empty directory (choose a new one)"
        )
    if name is not None:
        check_name(name, flag="name")
    observation_scaled_for(env_id)  # or AgentFormatError: what it observed is unknown
    env_kwargs = dict(env_kwargs or {})
    try:
        env = gym.make(env_id, **env_kwargs)
    except (VibrogymError, TypeError, ValueError) as exc:
        raise AgentFormatError(
            f"env {env_id!r} does not take env_kwargs {env_kwargs}: {exc}"
        ) from None
    if not trust:
        raise UntrustedAgentError(_trust_message(files))
    try:
        sb3 = algo_class(algo).load(model, device="cpu", custom_objects=_CUSTOM_OBJECTS)
    except Exception as exc:  # noqa: BLE001  (any failure to read the file is the file's)
        raise AgentFormatError(
            f"{str(model)!r} cannot be loaded as a {algo} model ({type(exc).__name__}: {exc})"
        ) from exc
    obs_space, act_space = env.observation_space, env.action_space
    env.close()
    if not isinstance(act_space, gym.spaces.Box):
        raise ParameterError(f"{env_id} acts in {act_space}, not a Box")
    if sb3.observation_space.shape != obs_space.shape or sb3.action_space.shape != act_space.shape:
        raise AgentFormatError(
            f"{str(model)!r} observes {sb3.observation_space.shape} and acts "
            f"{sb3.action_space.shape}, {env_id} with env_kwargs {env_kwargs} observes "
            f"{obs_space.shape} and acts {act_space.shape} (other env_kwargs?)"
        )
    if not (
        (sb3.action_space.low == act_space.low).all()
        and (sb3.action_space.high == act_space.high).all()
    ):
        raise AgentFormatError(
            f"{str(model)!r} acts in [{sb3.action_space.low}, "
            f"{sb3.action_space.high}], {env_id} in [-1, 1]"
        )
    norm = (
        None if vecnormalize is None else _load_vec_normalize(Path(vecnormalize), obs_space.shape)
    )
    if name is None:
        name = default_name(algo, env_id, int(sb3.num_timesteps))
    meta = new_agent_meta(
        sb3,
        name=name,
        algo=algo,
        policy=_policy_alias(algo, sb3.policy),
        env_id=env_id,
        env_kwargs=env_kwargs,
        normalize=norm is not None,
        seed=seed,
        extra={"source": {"model": str(model), **(source or {})}},
    )
    from vibrogym.agents.safe_policy import policy_spec

    policy_spec(sb3.policy)  # storable as plain data (SpecError), before anything is written
    json.dumps(_jsonable(meta))
    out.mkdir(parents=True, exist_ok=True)
    if norm is not None:
        norm.save(out / NORM_FILE)
    (out / CONFIG_FILE).write_text(
        yaml.safe_dump({env_id: _jsonable(config or {})}, sort_keys=False), encoding="utf-8"
    )
    _write_safe(out, sb3.policy, meta)
    return SavedAgent.load(out)


def import_zoo_run(
    path: str | Path,
    output: str | Path,
    *,
    trust: bool = False,
    model: str = "final",
    name: str | None = None,
) -> SavedAgent:
    """Convert an rl-zoo3 run (:func:`read_zoo_run`) to a safe-format agent in ``output``
    (:func:`import_sb3` with the run's algorithm, env, env kwargs, normalisation, seed and
    hyper-parameters; ``trust`` required)."""
    run = read_zoo_run(path, model)
    return import_sb3(
        run.model,
        output,
        algo=run.algo,
        env_id=run.env_id,
        env_kwargs=run.env_kwargs,
        vecnormalize=run.vecnormalize,
        trust=trust,
        name=name,
        seed=run.seed,
        config=run.hyperparams,
        source={"kind": "rl_zoo3", "run": str(run.path), "zoo_model": model},
    )
