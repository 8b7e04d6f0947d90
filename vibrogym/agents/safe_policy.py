"""Policies stored without pickle: architecture as JSON, weights as safetensors.

An SB3 ``model.zip`` keeps its policy class, spaces and keyword arguments as cloudpickle
blobs, and :func:`pickle.loads` runs whatever code the file's author put in them. The
vibrogym agent format (version 2, :mod:`vibrogym.agents.saved_agent`) instead stores:

* ``agent.json`` -> ``"policy_spec"``: the policy class *name* and its constructor keyword
  arguments as plain JSON (:func:`policy_spec`): numbers, strings, lists; spaces as
  ``{"type": "Box", "low": [...], "high": [...], "dtype": "float32"}``; classes
  (activation, optimizer, features extractor) as names looked up in fixed allow-lists;
* ``policy.safetensors``: the policy's ``state_dict`` (`safetensors
  <https://huggingface.co/docs/safetensors>`_: a JSON header plus raw tensor bytes, no
  code by design).

:func:`build_policy` rebuilds the class named by the algorithm's own ``policy_aliases``
(``MlpPolicy`` -> ``ActorCriticPolicy`` ...) with those arguments, then loads the weights
with a strict key and shape check. Anything not on the allow-lists is refused with
:class:`~vibrogym.agents.saved_agent.AgentFormatError`; nothing is imported by a name read
from the file. The rebuilt policy predicts exactly like the trained model
(``model.predict`` is ``model.policy.predict``).
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from vibrogym.errors import ParameterError

__all__ = ["build_policy", "policy_spec", "save_weights"]

#: Constructor arguments that hold classes, and the classes each may name.
_CLASS_ARGS = ("activation_fn", "optimizer_class", "features_extractor_class")
#: Recurrent (sb3-contrib) arguments SB3's ``_get_constructor_parameters`` leaves out.
_LSTM_ARGS = ("lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm")


class SpecError(ParameterError):
    """A policy spec cannot be written or read as plain data."""


def _allowed_classes(arg: str) -> dict[str, type]:
    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor

    nn = torch.nn
    lists = {
        "activation_fn": (
            nn.Tanh,
            nn.ReLU,
            nn.ELU,
            nn.LeakyReLU,
            nn.GELU,
            nn.SiLU,
            nn.Sigmoid,
            nn.Softplus,
            nn.Identity,
        ),
        "optimizer_class": (
            torch.optim.Adam,
            torch.optim.AdamW,
            torch.optim.SGD,
            torch.optim.RMSprop,
        ),
        "features_extractor_class": (FlattenExtractor,),
    }
    return {c.__name__: c for c in lists[arg]}


def _plain(name: str, value):
    """``value`` if it is plain JSON data (finite numbers), else :class:`SpecError`."""
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SpecError(f"policy argument {name} = {value!r} is not a finite number")
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(name, v) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(f"{name}.{k}", v) for k, v in value.items()}
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return _plain(name, value.item())
    raise SpecError(f"policy argument {name} = {value!r} cannot be stored as plain data")


def _space_to_json(name: str, space) -> dict:
    from gymnasium import spaces

    if type(space) is not spaces.Box:
        raise SpecError(f"policy argument {name}: only Box spaces are supported, got {space}")

    def bounds(a):  # +-inf as strings: strict JSON has no infinities
        return [
            v if math.isfinite(v) else ("inf" if v > 0 else "-inf")
            for v in np.asarray(a, dtype=float).ravel().tolist()
        ]

    return {
        "type": "Box",
        "shape": list(space.shape),
        "dtype": str(space.dtype),
        "low": bounds(space.low),
        "high": bounds(space.high),
    }


def _space_from_json(name: str, data) -> Any:
    from gymnasium import spaces

    if not isinstance(data, dict) or data.get("type") != "Box":
        raise SpecError(f"policy_spec {name}: {data!r} is not a Box space description")
    dtype = data.get("dtype")
    if dtype not in ("float32", "float64"):
        raise SpecError(f"policy_spec {name}.dtype = {dtype!r} is not float32 or float64")
    shape = tuple(data.get("shape", ()))
    if not all(isinstance(n, int) and n > 0 for n in shape) or not shape:
        raise SpecError(
            f"policy_spec {name}.shape = {data.get('shape')!r} is not a list of positive integers"
        )
    try:
        low = np.array([float(v) for v in data["low"]], dtype=dtype).reshape(shape)
        high = np.array([float(v) for v in data["high"]], dtype=dtype).reshape(shape)
    except (KeyError, TypeError, ValueError):
        raise SpecError(
            f"policy_spec {name}: low/high are not {int(np.prod(shape))} numbers each"
        ) from None
    return spaces.Box(low=low, high=high, shape=shape, dtype=dtype)


def policy_spec(policy) -> dict:
    """The JSON description of an SB3 policy: ``{"class": name, "kwargs": {...}}``.

    Raises :class:`SpecError` if an argument is neither plain data, a Box space nor an
    allow-listed class (then the policy cannot be stored safely).
    """
    params = dict(policy._get_constructor_parameters())
    params.pop("lr_schedule", None)  # a training-time schedule: rebuilt as a constant
    if hasattr(policy, "lstm_actor"):
        lstm = policy.lstm_actor
        params.update(
            lstm_hidden_size=lstm.hidden_size,
            n_lstm_layers=lstm.num_layers,
            shared_lstm=bool(policy.shared_lstm),
            enable_critic_lstm=policy.lstm_critic is not None,
        )
    kwargs = {}
    for name, value in params.items():
        if name in ("observation_space", "action_space"):
            kwargs[name] = _space_to_json(name, value)
        elif name in _CLASS_ARGS:
            allowed = _allowed_classes(name)
            cname = getattr(value, "__name__", None)
            if not isinstance(cname, str) or allowed.get(cname) is not value:
                raise SpecError(
                    f"policy argument {name} = {value!r} is not one of {sorted(allowed)}"
                )
            kwargs[name] = {"class": cname}
        else:
            kwargs[name] = _plain(name, value)
    return {"class": type(policy).__name__, "kwargs": kwargs}


def _policy_class(algo: str, alias: str, name: str | None) -> tuple[type, dict]:
    """The class that ``algo``'s policy aliases name ``alias`` (checked against the
    stored class ``name``) and the constructor arguments it needs beyond the spec."""
    if algo == "apg":  # vibrogym's own torch modules (vibrogym.agents.apg)
        from vibrogym.agents.apg import POLICY_ALIASES as aliases

        extra = {}
    else:
        from vibrogym.agents.train import algo_class

        aliases = algo_class(algo).policy_aliases
        extra = {"lr_schedule": lambda _: 0.0}  # SB3's: a training-time schedule
    cls = aliases.get(alias)
    if cls is None or cls.__name__ != name:
        raise SpecError(
            f"policy_spec.class = {name!r} is not the class of {algo} policy "
            f"{alias!r} ({None if cls is None else cls.__name__})"
        )
    return cls, extra


#: Largest layer width / LSTM size and count a spec may ask for (memory, not code, is
#: what a hostile spec could exhaust: the network is allocated before the weights load).
MAX_WIDTH, MAX_LAYERS = 4096, 16


#: Most parameters (and buffers) a policy may have: 20 MB of float32; the reference
#: agents' largest has ~13,000. Checked on the architecture (built on torch's ``meta``
#: device, which allocates nothing) before the real network is allocated.
MAX_PARAMETERS = 5_000_000


@contextlib.contextmanager
def _allocation_free(torch):
    """Build modules on torch's ``meta`` device (shapes only, no storage). SB3 moves its
    sub-networks ``.to(device)`` while it builds a policy, which a meta tensor cannot do,
    so ``Module.to`` is a no-op for the duration (the probe is discarded; this process
    builds no other module meanwhile)."""
    original = torch.nn.Module.to
    torch.nn.Module.to = lambda self, *args, **kwargs: self
    try:
        with torch.device("meta"):
            yield
    finally:
        torch.nn.Module.to = original


def _weights_size(weights: Path) -> int:
    """Number of values stored in a safetensors file, read from its header only (no tensor
    is loaded)."""
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(weights), framework="pt") as f:
            return sum(math.prod(f.get_slice(k).get_shape()) for k in f.keys())
    except (SafetensorError, OSError, ValueError) as exc:
        raise SpecError(f"{str(weights)!r} is not a readable safetensors file ({exc})") from None


def _check_sizes(kwargs: dict) -> None:
    def widths(value):
        if isinstance(value, dict):
            return [w for v in value.values() for w in widths(v)]
        return list(value) if isinstance(value, list) else [value]

    sizes = {
        "net_arch": widths(kwargs.get("net_arch") or []),
        "lstm_hidden_size": [kwargs.get("lstm_hidden_size", 1)],
    }
    for name, values in sizes.items():
        if len(values) > MAX_LAYERS or not all(
            isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH for w in values
        ):
            raise SpecError(
                f"policy_spec {name} = {kwargs.get(name)!r} is not at most "
                f"{MAX_LAYERS} layer sizes in [1, {MAX_WIDTH}]"
            )
    for name in ("n_lstm_layers", "n_critics"):
        value = kwargs.get(name, 1)
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= MAX_LAYERS:
            raise SpecError(
                f"policy_spec {name} = {value!r} is not an integer in [1, {MAX_LAYERS}]"
            )


def build_policy(algo: str, alias: str, spec: dict, weights: Path, device: str = "cpu"):
    """Rebuild a policy from :func:`policy_spec` output and load ``weights`` (safetensors).

    Parameters
    ----------
    algo : one of :data:`~vibrogym.agents.hyperparams.ALL_ALGOS`.
    alias : the policy name (SB3's ``MlpPolicy``, ``MlpLstmPolicy``; apg's ``linear``,
        ``mlp``).
    spec : ``agent.json``'s ``policy_spec``.
    weights : the ``policy.safetensors`` file.

    Returns
    -------
    The policy in evaluation mode (``predict`` as ``model.predict``).
    """
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    if not isinstance(spec, dict) or not isinstance(spec.get("kwargs"), dict):
        raise SpecError(f"policy_spec = {spec!r} is not {{'class': name, 'kwargs': {{...}}}}")
    cls, extra = _policy_class(algo, alias, spec.get("class"))
    kwargs = {}
    for name, value in spec["kwargs"].items():
        if name in ("observation_space", "action_space"):
            kwargs[name] = _space_from_json(name, value)
        elif name in _CLASS_ARGS:
            allowed = _allowed_classes(name)
            cname = value.get("class") if isinstance(value, dict) else None
            if cname not in allowed:
                raise SpecError(f"policy_spec {name} = {value!r} is not one of {sorted(allowed)}")
            kwargs[name] = allowed[cname]
        else:
            kwargs[name] = _plain(name, value)
    _check_sizes(kwargs)
    declared = _weights_size(weights)
    try:
        with torch.random.fork_rng(devices=[]):  # the throw-away init leaves torch's RNG alone
            with _allocation_free(torch):  # the architecture's size, no memory allocated
                probe = cls(**extra, **kwargs)
            size = sum(t.numel() for t in probe.state_dict().values())
            if size > MAX_PARAMETERS:
                raise SpecError(
                    f"policy_spec describes {size:,} parameters, more than the "
                    f"{MAX_PARAMETERS:,} allowed"
                )
            if size != declared:
                raise SpecError(
                    f"{str(weights)!r} does not match the policy described in "
                    f"agent.json: {declared:,} stored values for {size:,} "
                    f"parameters"
                )
            policy = cls(**extra, **kwargs)
    except TypeError as exc:
        raise SpecError(f"policy_spec kwargs do not fit {cls.__name__}: {exc}") from None
    try:
        state = load_file(str(weights), device=device)
    except (SafetensorError, OSError, ValueError) as exc:
        raise SpecError(f"{str(weights)!r} is not a readable safetensors file ({exc})") from None
    own = policy.state_dict()
    cast = sorted(k for k in state if k in own and state[k].dtype != own[k].dtype)
    if cast:  # load_state_dict would cast a BOOL or I8 tensor silently
        k = cast[0]
        raise SpecError(
            f"{str(weights)!r}: tensor {k!r} is stored as {state[k].dtype}, the "
            f"policy holds {own[k].dtype} ({len(cast)} tensor(s) of the wrong dtype)"
        )
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0:3]
        raise SpecError(
            f"{str(weights)!r} does not match the policy described in agent.json: {' '.join(first)}"
        ) from None
    policy.to(device)
    policy.set_training_mode(False)
    return policy


def save_weights(policy, path: Path) -> None:
    """Write the policy's ``state_dict`` as safetensors (contiguous CPU copies)."""
    from safetensors.torch import save_file

    state = {k: v.detach().cpu().contiguous().clone() for k, v in policy.state_dict().items()}
    save_file(state, str(path), metadata={"format": "vibrogym-policy"})
