"""Typed hyper-parameter configs of the learned agents, read from YAML (no torch needed).

File format (the rl-baselines3-zoo convention, ``hyperparams/<algo>.yml``): one file per
algorithm, top-level keys are env ids plus an optional ``default`` block; the block of the
requested env id is merged over ``default`` (rl-zoo3 itself does not merge, so the shipped
files make each env block complete with a YAML merge key ``<<: *default``; then the same
file works with ``python -m rl_zoo3.train -conf``).

An env the file does not name trains with the ``default`` block alone (and its
:attr:`AgentConfig.source` says so): a new plant of :mod:`vibrogym.envs.catalog` has agent
configs before anyone tunes them. Its own block (with ``<<: *default``) is needed only to
tune it, or for rl-zoo3, which looks the env id up and has no fallback. A file with neither
the env's block nor ``default`` is refused. Keys of a block:

``policy``
    SB3 policy name (``MlpPolicy``; ``MlpLstmPolicy`` for ``recurrent_ppo``).
``n_envs``, ``n_timesteps``
    Copies of the native vector env, and the training budget in env steps (all copies
    together). PyYAML reads ``1e6`` as a *string*: numeric strings and ``!!float 1e6`` are
    accepted, and an integer field must hold a whole number.
``normalize``
    ``true``/``false`` or a mapping of ``VecNormalize`` arguments (``norm_obs``,
    ``norm_reward``, ``clip_obs``, ``clip_reward``, ``epsilon``). rl-zoo3's evaluated
    strings (``"{'norm_obs': True}"``) are refused: nothing here is ever ``eval``-ed.
``policy_kwargs``
    A mapping (``net_arch``, ``activation_fn`` by name: one of :data:`ACTIVATIONS`,
    ``log_std_init``, ``ortho_init``, ``lstm_hidden_size`` ...); rl-zoo3's ``"dict(...)"``
    strings are refused.
``env_kwargs``
    Keyword arguments of the env (``gymnasium.make(env_id, **env_kwargs)``).
everything else
    Keyword arguments of the algorithm, checked against :data:`ALGO_KWARGS` (for ``apg``,
    :mod:`vibrogym.agents.apg`: ``learning_rate``, ``horizon``, ``max_grad_norm``; its
    ``policy`` is ``linear`` or ``mlp``, its ``policy_kwargs`` :data:`APG_POLICY_KWARGS`,
    and ``normalize`` must be false).
    ``learning_rate`` and ``clip_range`` may be a schedule ``lin_<x>`` (linear from ``x`` at
    the start to 0 at the end, rl-zoo3's meaning), parsed by :func:`parse_schedule`.
    TD3/SAC accept rl-zoo3's ``noise_type`` (``normal`` | ``ornstein-uhlenbeck``) and
    ``noise_std``.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from pathlib import Path
from typing import Any


from vibrogym.errors import InputFileError, OptionError, ParameterError, did_you_mean
from vibrogym.safe_yaml import YAMLInputError, load_yaml

#: The stable-baselines3 / sb3-contrib algorithms.
ALGOS = ("ppo", "sac", "td3", "recurrent_ppo")
#: Every trainer of ``vibrogym train``: the SB3 ones and vibrogym's analytic policy
#: gradient (:mod:`vibrogym.agents.apg`, back-propagation through the torch backend).
ALL_ALGOS = ALGOS + ("apg",)
DEFAULT_POLICY = {
    "ppo": "MlpPolicy",
    "sac": "MlpPolicy",
    "td3": "MlpPolicy",
    "recurrent_ppo": "MlpLstmPolicy",
    "apg": "linear",
}
POLICIES = {
    "ppo": ("MlpPolicy",),
    "sac": ("MlpPolicy",),
    "td3": ("MlpPolicy",),
    "recurrent_ppo": ("MlpLstmPolicy",),
    "apg": ("linear", "mlp"),
}

_ON_POLICY = {
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "clip_range_vf",
    "normalize_advantage",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "use_sde",
    "sde_sample_freq",
    "target_kl",
    "stats_window_size",
}
_OFF_POLICY = {
    "learning_rate",
    "buffer_size",
    "learning_starts",
    "batch_size",
    "tau",
    "gamma",
    "train_freq",
    "gradient_steps",
    "optimize_memory_usage",
    "stats_window_size",
    "noise_type",
    "noise_std",
}
#: Algorithm keyword arguments a config may set (the SB3 / sb3-contrib constructor names).
ALGO_KWARGS = {
    "ppo": _ON_POLICY,
    "recurrent_ppo": _ON_POLICY,
    "sac": _OFF_POLICY
    | {
        "ent_coef",
        "target_update_interval",
        "target_entropy",
        "use_sde",
        "sde_sample_freq",
        "use_sde_at_warmup",
    },
    "td3": _OFF_POLICY | {"policy_delay", "target_policy_noise", "target_noise_clip"},
    # APG: Adam's step size, the truncated back-propagation window (env steps) and the
    # gradient-norm clip (:mod:`vibrogym.agents.apg`)
    "apg": {"learning_rate", "horizon", "max_grad_norm"},
}
#: Integer-valued algorithm arguments (whole numbers, ``1e5`` strings allowed).
_INT_KWARGS = {
    "n_steps",
    "batch_size",
    "n_epochs",
    "buffer_size",
    "learning_starts",
    "gradient_steps",
    "sde_sample_freq",
    "target_update_interval",
    "policy_delay",
    "stats_window_size",
    "train_freq",
    "horizon",
}
_BOOL_KWARGS = {"normalize_advantage", "use_sde", "use_sde_at_warmup", "optimize_memory_usage"}
_SCHEDULE_KWARGS = {"learning_rate", "clip_range", "clip_range_vf"}
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")

#: Activation functions by name (resolved to ``torch.nn`` classes when the model is built).
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu", "gelu")
POLICY_KWARGS = {
    "net_arch",
    "activation_fn",
    "log_std_init",
    "ortho_init",
    "squash_output",
    "full_std",
    "use_expln",
    "n_critics",
    "share_features_extractor",
    "lstm_hidden_size",
    "n_lstm_layers",
    "shared_lstm",
    "enable_critic_lstm",
}
#: ``policy_kwargs`` of the APG policies (:mod:`vibrogym.agents.apg`): past actions fed
#: back, the output map, and the MLP's layers.
APG_POLICY_KWARGS = {"action_window", "squash", "net_arch", "activation_fn"}
#: Output maps of the APG policies into the action range.
SQUASHES = ("tanh", "clip")
NORMALIZE_KWARGS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}
RESERVED = {"policy", "n_envs", "n_timesteps", "normalize", "policy_kwargs", "env_kwargs"}

#: The shipped configs (``vibrogym/configs/agents/<algo>.yml``, package data).
CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs" / "agents"

_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


@dataclasses.dataclass(frozen=True)
class LinearSchedule:
    """rl-zoo3's ``lin_<x>``: ``value(progress_remaining) = progress_remaining * initial``.

    SB3 calls a schedule with the remaining progress (1 at the start, 0 at the end).
    """

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial

    def __str__(self) -> str:
        return f"lin_{self.initial:g}"


def parse_number(
    name: str, value, integer: bool = False, low: float = float("-inf"), high: float = float("inf")
):
    """A YAML number, also from a numeric string (PyYAML reads ``1e6`` as ``'1e6'``).

    Raises :class:`ParameterError` naming ``name`` for booleans, non-numeric strings,
    non-whole values of integer fields and values outside ``[low, high]``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if isinstance(value, str):
        if not _NUMBER.match(value.strip()):
            raise ParameterError(f"{name} must be a number, got the string {value!r}")
        value = float(value)
    if integer:
        if float(value) != int(value):
            raise ParameterError(f"{name} = {value!r} must be a whole number")
        value = int(value)
    if not low <= value <= high:
        raise ParameterError(f"{name} = {value!r} is outside the allowed range [{low:g}, {high:g}]")
    return value


def parse_schedule(name: str, value):
    """A constant (number or numeric string) or ``lin_<x>`` -> :class:`LinearSchedule`.

    No other form is accepted; strings are never evaluated.
    """
    if isinstance(value, str) and value.startswith("lin_"):
        return LinearSchedule(parse_number(name, value[4:], low=0.0))
    if isinstance(value, str) and not _NUMBER.match(value.strip()):
        raise ParameterError(
            f"{name} = {value!r} is neither a number nor a schedule "
            "'lin_<number>' (e.g. 'lin_3e-4')"
        )
    return float(parse_number(name, value))


def activation_class(name: str):
    """The ``torch.nn`` class of an activation named in :data:`ACTIVATIONS` (imports torch)."""
    import torch.nn as nn

    return {
        "relu": nn.ReLU,
        "tanh": nn.Tanh,
        "elu": nn.ELU,
        "leaky_relu": nn.LeakyReLU,
        "gelu": nn.GELU,
    }[name]


def check_env_id(env_id: str) -> str:
    """Raise :class:`ParameterError` (with close matches) unless ``env_id`` is a vibrogym id."""
    from vibrogym.envs import ENV_IDS

    if env_id not in ENV_IDS:
        hint = did_you_mean(env_id, ENV_IDS, n=3, cutoff=0.5)
        raise ParameterError(f"env id {env_id!r} is not one of {sorted(ENV_IDS)}{hint}")
    return env_id


def check_algo(algo: str) -> str:
    if algo not in ALL_ALGOS:
        close = difflib.get_close_matches(str(algo), ALL_ALGOS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ParameterError(f"algo = {algo!r} is not one of {list(ALL_ALGOS)}{hint}")
    return algo


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    """The validated hyper-parameters of one (algorithm, env) training run."""

    algo: str
    env_id: str
    policy: str
    n_envs: int
    n_timesteps: int
    normalize: bool
    normalize_kwargs: dict[str, Any]
    policy_kwargs: dict[str, Any]
    env_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any]
    source: str = ""

    def replace(self, **changes) -> AgentConfig:
        """A copy with fields changed (command-line overrides), re-validated."""
        d = self.to_dict()
        for key, value in changes.items():
            if key not in RESERVED:
                raise OptionError(
                    f"cannot override {key!r}; overridable fields are {sorted(RESERVED)}"
                )
            d[key] = value
        return from_dict(self.algo, self.env_id, d, self.source)

    def to_dict(self) -> dict[str, Any]:
        """The config as a YAML-serialisable block (schedules back to ``lin_<x>``)."""
        out: dict[str, Any] = {
            "policy": self.policy,
            "n_envs": self.n_envs,
            "n_timesteps": self.n_timesteps,
            "normalize": dict(self.normalize_kwargs) if self.normalize_kwargs else self.normalize,
        }
        if self.policy_kwargs:
            out["policy_kwargs"] = dict(self.policy_kwargs)
        if self.env_kwargs:
            out["env_kwargs"] = dict(self.env_kwargs)
        for k, v in self.algo_kwargs.items():
            out[k] = str(v) if isinstance(v, LinearSchedule) else v
        return out


def _mapping(name: str, value) -> dict:
    if value is None:
        return {}
    if isinstance(value, str):
        raise ParameterError(
            f"{name} must be a YAML mapping, got the string {value!r} "
            "(rl-zoo3's Python-expression strings are not evaluated)"
        )
    if not isinstance(value, dict):
        raise ParameterError(f"{name} must be a mapping, got {value!r}")
    return dict(value)


def _unknown(name: str, keys, allowed) -> None:
    bad = sorted(set(keys) - set(allowed))
    if bad:
        hint = "".join(f"; {k!r}{h}" for k in bad if (h := did_you_mean(k, sorted(allowed))))
        raise ParameterError(f"{name}: unknown key(s) {bad}; allowed are {sorted(allowed)}{hint}")


def _net_arch(value):
    where = "policy_kwargs.net_arch"
    if isinstance(value, dict):
        _unknown(where, value, {"pi", "vf", "qf"})
        return {k: _net_arch(v) for k, v in value.items()}
    if not isinstance(value, (list, tuple)):
        raise ParameterError(
            f"{where} must be a list of layer widths or a mapping pi/vf/qf, got {value!r}"
        )
    return [
        parse_number(f"{where}[{i}]", w, integer=True, low=1, high=4096)
        for i, w in enumerate(value)
    ]


def _policy_kwargs(value, algo: str) -> dict:
    pk = _mapping("policy_kwargs", value)
    _unknown("policy_kwargs", pk, APG_POLICY_KWARGS if algo == "apg" else POLICY_KWARGS)
    if "net_arch" in pk:
        pk["net_arch"] = _net_arch(pk["net_arch"])
    if "activation_fn" in pk and pk["activation_fn"] not in ACTIVATIONS:
        raise ParameterError(
            f"policy_kwargs.activation_fn = {pk['activation_fn']!r} is not one "
            f"of {list(ACTIVATIONS)}"
        )
    for key in ("lstm_hidden_size", "n_lstm_layers", "n_critics"):
        if key in pk:
            pk[key] = parse_number(f"policy_kwargs.{key}", pk[key], integer=True, low=1, high=4096)
    if "action_window" in pk:
        pk["action_window"] = parse_number(
            "policy_kwargs.action_window", pk["action_window"], integer=True, low=0, high=64
        )
    if "squash" in pk and pk["squash"] not in SQUASHES:
        raise ParameterError(
            f"policy_kwargs.squash = {pk['squash']!r} is not one of {list(SQUASHES)}"
        )
    if "log_std_init" in pk:
        pk["log_std_init"] = float(parse_number("policy_kwargs.log_std_init", pk["log_std_init"]))
    return pk


def _normalize(value) -> tuple[bool, dict]:
    if isinstance(value, bool):
        return value, {}
    kw = _mapping("normalize", value)
    _unknown("normalize", kw, NORMALIZE_KWARGS)
    for key in ("clip_obs", "clip_reward", "epsilon"):
        if key in kw:
            kw[key] = float(parse_number(f"normalize.{key}", kw[key], low=0.0))
    return True, kw


def _algo_kwargs(algo: str, block: dict) -> dict:
    kw = {k: v for k, v in block.items() if k not in RESERVED}
    _unknown(f"{algo} hyper-parameters", kw, ALGO_KWARGS[algo])
    for key, value in list(kw.items()):
        if key in _SCHEDULE_KWARGS:
            kw[key] = parse_schedule(key, value)
        elif key in _BOOL_KWARGS:
            if not isinstance(value, bool):
                raise ParameterError(f"{key} = {value!r} must be true or false")
        elif key == "noise_type":
            if value not in NOISE_TYPES:
                raise ParameterError(f"noise_type = {value!r} is not one of {list(NOISE_TYPES)}")
        elif key == "target_kl" and value is None:
            continue
        elif key in _INT_KWARGS:
            kw[key] = parse_number(key, value, integer=True, low=1)
        elif (
            key in ("ent_coef", "target_entropy")
            and isinstance(value, str)
            and value.startswith("auto")
        ):
            continue  # SAC's "auto" / "auto_0.1"
        else:
            kw[key] = float(parse_number(key, value))
    return kw


def from_dict(algo: str, env_id: str, block: dict, source: str = "") -> AgentConfig:
    """Validate one merged config block (see the module docstring) into an :class:`AgentConfig`."""
    check_algo(algo)
    if not isinstance(block, dict):
        raise ParameterError(f"the config block of {env_id!r} must be a mapping, got {block!r}")
    policy = block.get("policy", DEFAULT_POLICY[algo])
    if policy not in POLICIES[algo]:
        raise ParameterError(f"policy = {policy!r} is not one of {list(POLICIES[algo])} for {algo}")
    normalize, normalize_kwargs = _normalize(block.get("normalize", False))
    if algo == "apg" and normalize:
        raise ParameterError(
            f"normalize = {block.get('normalize')!r}: apg trains on the env's "
            f"scaled observations through the differentiable plant and has "
            f"no normalisation; set normalize: false"
        )
    return AgentConfig(
        algo=algo,
        env_id=env_id,
        policy=policy,
        n_envs=parse_number("n_envs", block.get("n_envs", 1), integer=True, low=1, high=4096),
        n_timesteps=parse_number(
            "n_timesteps", block.get("n_timesteps", 100_000), integer=True, low=1, high=10**10
        ),
        normalize=normalize,
        normalize_kwargs=normalize_kwargs,
        policy_kwargs=_policy_kwargs(block.get("policy_kwargs"), algo),
        env_kwargs=_mapping("env_kwargs", block.get("env_kwargs")),
        algo_kwargs=_algo_kwargs(algo, block),
        source=source,
    )


def load_config(algo: str, env_id: str, path: str | Path | None = None) -> AgentConfig:
    """Read the config of ``algo`` on ``env_id`` from ``path`` (default the shipped
    ``vibrogym/configs/agents/<algo>.yml``): the env's block merged over ``default``, or
    ``default`` alone when the file names no block for the env (the config's ``source``
    then ends with ``(default block)``).

    Raises
    ------
    ParameterError
        Unknown ``algo`` or ``env_id`` (with close matches), a file that is not a mapping,
        one with neither a block for ``env_id`` nor a ``default`` block, or an invalid
        value (named with the allowed range).
    InputFileError
        ``path`` does not exist.
    """
    check_algo(algo)
    check_env_id(env_id)
    path = Path(path) if path is not None else CONFIG_DIR / f"{algo}.yml"
    if not path.is_file():
        raise InputFileError(f"config file {str(path)!r} does not exist")
    try:
        data = load_yaml(path)
    except YAMLInputError as exc:
        raise ParameterError(f"config file {str(path)!r}: {exc}") from None
    if not isinstance(data, dict):
        raise ParameterError(
            f"config file {str(path)!r} must map env ids (and 'default') to blocks"
        )
    if env_id not in data and "default" not in data:
        raise ParameterError(
            f"config file {str(path)!r} has no block for {env_id!r} and no "
            f"'default' block; it has {sorted(map(str, data))}"
        )
    block = {**_mapping("default", data.get("default")), **_mapping(env_id, data.get(env_id))}
    source = str(path) if env_id in data else f"{path} (default block)"
    return from_dict(algo, env_id, block, source)
