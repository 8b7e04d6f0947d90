"""A per-process cache of designed controllers, so a worker designs each controller once.

A benchmark job designs its controller on a freshly made env before the episode's reset
(:func:`vibrogym.evaluation.runner.make_controller`), so the design depends on the env's
configuration (id, keyword arguments, episode length) and the controller's spec (baseline
name and options, or agent path and digest), never on the job's seed or scenario. Jobs that
differ only in those share one design: the first one designs it, the others get a deep copy.
Measured on ``vibrogym bench --task inverted_l_impulse`` (15 jobs per controller), designs
took 52 % of the serial wall time (pole placement 6 s, LVQ 4-5 s, the equal-prior LQG 1.6 s
per design), see ``benchmarks/bench_wall_time.py``.

Copies are exact: a cached controller is stored right after its design (before any episode
has touched its state) and handed out as ``copy.deepcopy``, with every object of the old env
(its wrapper chain, the unwrapped env and its core) mapped to the corresponding object of the
new job's env through ``deepcopy``'s memo, so a controller that keeps a reference to its env
(a tachometer reading, the observation scale) reads the new env. ``tests/test_design_cache.py``
checks that every job of a task's test split scores bit-identically with and without the
cache.
"""

from __future__ import annotations

import copy
import json
import os
from collections import OrderedDict
from collections.abc import Callable

from vibrogym.baselines.batch import env_layers

#: Designs kept per process (least recently used dropped first); a task has about 15
#: controllers per env configuration. The environment variable ``VIBROGYM_DESIGN_CACHE``
#: overrides it (``0`` switches the cache off: every job designs anew, as before the cache;
#: ``benchmarks/bench_wall_time.py`` times both).
MAX_DESIGNS = 32


def configured_size() -> int:
    """:data:`MAX_DESIGNS`, or the non-negative integer in ``VIBROGYM_DESIGN_CACHE``."""
    text = os.environ.get("VIBROGYM_DESIGN_CACHE")
    if text is None:
        return MAX_DESIGNS
    if not text.strip().isdigit():
        from vibrogym.errors import ParameterError

        raise ParameterError(
            f"VIBROGYM_DESIGN_CACHE = {text!r} must be a non-negative integer "
            f"(designs kept per process; 0 = no cache)"
        )
    return int(text)


class DesignCache:
    """Designed controllers keyed by their design configuration (see the module docstring).

    Parameters
    ----------
    max_designs : number of designs kept (LRU); 0 designs every controller anew. Default:
        :func:`configured_size`.
    """

    def __init__(self, max_designs: int | None = None):
        self.max_designs = configured_size() if max_designs is None else int(max_designs)
        self._designs: OrderedDict[str, tuple[object, list]] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def controller(self, key: str, env, design: Callable):
        """The controller for ``env``: ``design(env)`` on a miss, a copy of the cached one on a hit.

        Parameters
        ----------
        key : the design configuration (:func:`design_key`).
        env : the job's freshly made, not yet reset env.
        design : ``design(env) -> controller``.

        Returns
        -------
        A controller that acts on ``env`` exactly as ``design(env)`` would.
        """
        if self.max_designs == 0:
            return design(env)
        new_layers = env_layers(env)
        cached = self._designs.get(key)
        if cached is None:
            self.misses += 1
            controller = design(env)
            # the stored copy keeps references to this env's objects (memo maps them to
            # themselves), so playing the returned controller never changes it
            memo = {id(layer): layer for layer in new_layers}
            self._designs[key] = (copy.deepcopy(controller, memo), new_layers)
            if len(self._designs) > self.max_designs:
                self._designs.popitem(last=False)
            return controller
        self.hits += 1
        self._designs.move_to_end(key)
        stored, old_layers = cached
        if len(old_layers) != len(new_layers) or any(
            type(a) is not type(b) for a, b in zip(old_layers, new_layers)
        ):
            raise RuntimeError(
                f"design cache: the env of key {key[:60]!r} has another "
                "wrapper chain than the one its design was made on"
            )
        memo = {id(old): new for old, new in zip(old_layers, new_layers)}
        return copy.deepcopy(stored, memo)


def design_key(env_id: str, env_kwargs: dict, episode_length_s, controller_config: dict) -> str:
    """The canonical JSON of what a design may depend on (not the seed, not the scenario)."""
    return json.dumps(
        {
            "env_id": env_id,
            "env_kwargs": env_kwargs,
            "episode_length_s": episode_length_s,
            "controller": controller_config,
        },
        sort_keys=True,
        separators=(",", ":"),
        default=repr,
    )
