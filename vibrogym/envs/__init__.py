"""Gymnasium environments of vibrogym, registered with Gymnasium when this package is imported
(which ``import vibrogym`` arranges in either import order, see :mod:`vibrogym`).

The envs and their declared capabilities are listed once, in :mod:`vibrogym.envs.catalog`
(:data:`ENV_IDS` below derives from it); today:

| id | module |
|---|---|
| ``vibrogym/InvertedL-v1`` | :mod:`vibrogym.envs.inverted_l` |
| ``vibrogym/ViscoelasticBeam-v1`` | :mod:`vibrogym.envs.beam` |
| ``vibrogym/AMBSpindle-v1`` | :mod:`vibrogym.envs.amb` |

The registered ``vector_entry_point`` of each id is a small factory (:func:`make_vector_env`)
that dispatches on the keyword ``backend``: ``"numpy"`` (default) gives the native numpy
vector env of :data:`ENV_IDS`, ``"torch"`` the :class:`~vibrogym.envs.torch_backend.TorchVectorEnv`
(an env whose catalog entry names a torch env of its own, ``torch_vector_entry_point``, gets
that one: the AMB's :class:`~vibrogym.envs.amb_torch.AMBTorchVectorEnv`; torch is imported
only then, see ``docs/backends.md``).

Both entry points are registered as strings (``"vibrogym.envs:vector_InvertedL_v1"``: that
factory bound to its id, see :func:`vector_entry_point`), so ``gymnasium.spec(id).to_json()``
serialises every spec (Gymnasium cannot serialise callables; Minari's ``DataCollector``
stores the spec as JSON).
"""

from __future__ import annotations

import functools
import re

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from vibrogym.envs import catalog
from vibrogym.envs.catalog import ENVS
from vibrogym.errors import ParameterError, check_choice

#: ``{id: (entry point, vector entry point)}``, derived from :data:`vibrogym.envs.catalog.ENVS`.
ENV_IDS = {e.id: (e.entry_point, e.vector_entry_point) for e in ENVS}

#: Values of the ``backend`` keyword of ``gym.make_vec(..., vectorization_mode="vector_entry_point")``.
BACKENDS = ("numpy", "torch")


def make_vector_env(
    env_id: str, num_envs: int = 1, *, backend: str = "numpy", device=None, **kwargs
):
    """The native vector env of ``env_id`` with ``num_envs`` copies on ``backend``.

    Parameters
    ----------
    env_id : a registered id (:func:`vibrogym.envs.catalog.entry`, temporary entries too).
    num_envs : number of copies.
    backend : ``"numpy"`` (default: the env's numpy vector env) or ``"torch"``
        (:class:`~vibrogym.envs.torch_backend.TorchVectorEnv`, or the env's own torch env
        that its catalog entry names: for the AMB the differentiable
        :class:`~vibrogym.envs.amb_torch.AMBTorchVectorEnv`).
    device : torch device (``"cpu"``, ``"cuda"`` ...; default ``"cpu"``); only with
        ``backend="torch"``.
    **kwargs : the vector env's keyword arguments (``autoreset_mode``, ``render_mode``,
        ``dtype``, the env's configuration).
    """
    check_choice("backend", backend, BACKENDS)
    if backend == "numpy":
        if device is not None:
            raise ParameterError(
                f"device = {device!r} needs backend='torch' (the numpy backend runs on the host)"
            )
        # the catalog's entry (a catalog.temporary one too), not ENV_IDS: built at import
        vector = catalog.entry(env_id).vector_entry_point
        return load_env_creator(vector)(num_envs=num_envs, **kwargs)
    try:
        from vibrogym.envs.torch_backend import TorchVectorEnv  # torch only when asked for
    except ModuleNotFoundError as exc:
        if exc.name != "torch":
            raise
        raise ModuleNotFoundError(
            "backend='torch' needs PyTorch (pip install torch); the "
            "default backend='numpy' does not",
            name="torch",
        ) from None
    device = "cpu" if device is None else device
    own = catalog.entry(env_id).torch_vector_entry_point  # an env's own torch env (AMB)
    if own is not None:
        return load_env_creator(own)(num_envs=num_envs, device=device, **kwargs)
    return TorchVectorEnv(env_id, num_envs, device=device, **kwargs)


def vector_entry_point(env_id: str) -> str:
    """The registered string vector entry point of ``env_id``: ``"vibrogym.envs:vector_<name>"``,
    a module attribute holding :func:`make_vector_env` bound to the id."""
    return f"{__name__}:vector_{re.sub(r'[^0-9A-Za-z]', '_', env_id.split('/')[-1])}"


for _env_id in ENV_IDS:  # the attributes the string entry points name
    globals()[vector_entry_point(_env_id).split(":")[1]] = functools.partial(
        make_vector_env, _env_id
    )


def register_envs() -> None:
    """Register every env id with Gymnasium (idempotent).

    ``max_episode_steps`` is None: each env truncates itself at its ``episode_length_s``, so a
    user-chosen length is not overridden by a default ``TimeLimit``.
    """
    for env_id, (entry, _) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry,
                vector_entry_point=vector_entry_point(env_id),
                max_episode_steps=None,
            )


register_envs()
