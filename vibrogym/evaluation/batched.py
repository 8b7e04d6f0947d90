"""Batched evaluation: a controller's jobs on one env play as one native vector env.

A benchmark's jobs come in groups that share everything but the scenario and the seed (a
controller on a task's test scenarios with 5 evaluation seeds each, or on its 12
validation samples with 2). :func:`run_batch` plays such a group as the copies of one
native vector env (``vibrogym.envs.make_vector_env``, copy ``i`` seeded with job ``i``'s
seed and reset with its scenario's options), the controller designed once on a single env
(through the runner's design cache) and played on the batch through
:func:`vibrogym.baselines.batch.for_batch` (one array operation per step for the
batch-capable controllers and the agents, one copy per env copy for the others). Each
copy's episode (:meth:`vibrogym.rollout.Episode.copy`) is scored by the runner's own
scoring (:func:`vibrogym.evaluation.runner._score_job`), with the open loop of the same
scenarios and seeds played as one batch too, and becomes one store row, keyed as a
per-episode job.

Copy ``i`` of a vector env follows the single env seeded with the same seed up to the
rounding of a block product (the env's batched step adds in another order than its
single-copy step), so a batched row equals its per-episode row to rounding, not bit for
bit; an agent's float32 network forward on the block rounds at float32 level (1.2e-7 in
an action), unless ``exact_agents`` plays it one copy at a time (its forward as alone,
no faster than per episode). ``benchmarks/bench_wall_time.py --batched`` measures the
largest relative difference of every metric over whole task boards (docs/performance.md,
"Batched evaluation"). A batch that fails is played again job by job, so a failing seed
is recorded with its own error and the others as usual.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from vibrogym.evaluation.suites import Job
from vibrogym.schema import canonical_json

#: Copies per batch by default (a controller's jobs on a task's test split are 15-20, on
#: its validation split 24).
DEFAULT_BATCH_SIZE = 32


def batch_key(job: Job) -> str:
    """What the jobs of one batch share: the job's configuration without its seed and
    scenario (the env, its keywords and episode length, the controller; the design
    depends on nothing else, see :mod:`vibrogym.evaluation.design_cache`)."""
    config = job.config()
    del config["seed"], config["scenario"]
    return canonical_json(config)


def make_batches(jobs, size: int) -> list[list[Job]]:
    """``jobs`` grouped by :func:`batch_key` (first appearance order), in chunks of at most
    ``size`` (1: every job alone, the per-episode runner)."""
    groups: dict[str, list[Job]] = {}
    for job in jobs:
        groups.setdefault(batch_key(job), []).append(job)
    return [group[k : k + size] for group in groups.values() for k in range(0, len(group), size)]


def make_vector_env(job: Job, n: int):
    """The native vector env of ``n`` copies of ``job``'s env (same keywords as the
    runner's single env, :func:`~vibrogym.evaluation.runner.env_kwargs`)."""
    import vibrogym  # noqa: F401  (registers the envs in worker processes)
    from vibrogym.envs import make_vector_env as native
    from vibrogym.evaluation.runner import env_kwargs

    return native(job.env_id, n, **env_kwargs(job))


def _play(jobs: list[Job], controller_factory, exact_agents: bool = False):
    """Play ``jobs`` (one batch) with ``controller_factory(single_env)``'s controller:
    ``(episode, per-copy evaluation hints, design seconds, episode seconds)``; an agent takes
    its float32 block forward unless ``exact_agents``
    (:func:`vibrogym.baselines.batch.for_batch`). Each copy's ``evaluation_hints`` are read
    as its episode ends (they depend on its scenario: natural frequencies after a payload
    change, excitation end), before an autoreset restarts it."""
    from vibrogym.baselines.batch import for_batch
    from vibrogym.evaluation.runner import make_env, one_torch_thread
    from vibrogym.rollout import rollout

    first = jobs[0]
    t0 = time.perf_counter()
    single = make_env(first)
    vec = make_vector_env(first, len(jobs))
    hints: list = [None] * len(jobs)

    def read_hints(ended):
        for i in ended:
            hints[i] = vec.unwrapped.evaluation_hints(int(i))

    try:
        with one_torch_thread(first):
            controller = for_batch(
                controller_factory(single), single, vec, float32_blocks=not exact_agents
            )
            t1 = time.perf_counter()
            ep = rollout(
                vec,
                controller,
                seed=[job.seed for job in jobs],
                options=[job.scenario_options or None for job in jobs],
                on_copy_end=read_hints,
            )
            wall = time.perf_counter() - t1
    finally:
        single.close()
        vec.close()
    return ep, hints, t1 - t0, wall


@lru_cache(maxsize=16)
def _open_loop_batch(references: tuple[Job, ...]) -> list[np.ndarray]:
    """Open-loop outputs of each reference job (one batch; cached per worker)."""
    from vibrogym.baselines.structural import OpenLoop
    from vibrogym.scoring.episode import scored_signals

    ep, hints, _, _ = _play(list(references), lambda env: OpenLoop(env.action_space.shape))
    return [scored_signals(ep.copy(i), hints[i])[0] for i in range(len(references))]


def run_batch(
    jobs: list[Job],
    save_series: bool = False,
    trust_agents: bool = False,
    exact_agents: bool = False,
):
    """Play one batch; return ``(metrics, series, timings)`` per job, as
    :func:`~vibrogym.evaluation.runner.run_job` does for one (``design_s`` and
    ``episode_s`` are the batch's divided by its size). ``exact_agents``: an agent's network
    runs one copy at a time, as per episode (default: its block forward, equal to float32
    rounding)."""
    from vibrogym.evaluation.runner import (
        _score_job,
        cached_controller,
        needs_open_loop,
        open_loop_job,
    )

    jobs = list(jobs)
    first = jobs[0]
    ep, hints, design_s, wall = _play(
        jobs, lambda env: cached_controller(first, env, trust_agents), exact_agents
    )
    y_open: Sequence[np.ndarray | None] = [None] * len(jobs)
    if needs_open_loop(first, hints[0]):
        y_open = _open_loop_batch(tuple(open_loop_job(job) for job in jobs))
    timings = {"design_s": design_s / len(jobs), "episode_s": wall / len(jobs)}
    return [
        (*_score_job(job, None, ep.copy(i), hints[i], save_series, y_open[i]), timings)
        for i, job in enumerate(jobs)
    ]


def run_batch_safe(
    jobs: list[Job], save_series: bool, trust_agents: bool = False, exact_agents: bool = False
) -> list:
    """Worker entry point: :func:`run_batch` as the runner's result tuples (one per job);
    a batch that raises is played again job by job (each failure recorded with its own
    traceback)."""
    from vibrogym.evaluation.runner import _run_one

    if len(jobs) == 1:
        return [_run_one(jobs[0], save_series, trust_agents)]
    start = time.time()
    try:
        results = run_batch(jobs, save_series, trust_agents, exact_agents)
    except Exception:  # noqa: BLE001  (each job again, alone, to record its own outcome)
        return [_run_one(job, save_series, trust_agents) for job in jobs]
    return [
        (job, "done", metrics, series, timings, None, start)
        for job, (metrics, series, timings) in zip(jobs, results)
    ]
