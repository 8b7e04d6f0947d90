"""Run benchmark jobs: one seeded episode per job, scored and written to the results store.

Jobs that differ only in their scenario and seed play together as the copies of one vector
env (:mod:`vibrogym.evaluation.batched`, ``run_jobs(batch_size=...)``); each is still
scored and stored as its own row.

A job (:class:`vibrogym.evaluation.suites.Job`) names an env, a scenario, a controller (a
baseline or a saved agent) and a seed. :func:`run_job` plays it and scores it
(:func:`vibrogym.scoring.episode.score_episode`: :func:`vibrogym.scoring.metrics.episode_metrics`
on the env's noise-free outputs and its applied physical commands, ``evaluation_hints`` of
the env core), with the open loop of the same env, scenario and seed as the reference of the
modal attenuations.

:func:`run_jobs` runs the pending jobs of a store on local worker processes
(``concurrent.futures``) or on Ray (optional), writing each finished job from the parent
process in its own transaction: an interrupted run (Ctrl-C, ``kill -9``) resumes where it
stopped, with no job lost or duplicated (see :mod:`vibrogym.evaluation.store`). Local
workers exit when the parent dies (:func:`exit_with_parent`), so a killed bench leaves no
process behind.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from functools import lru_cache
from typing import Callable, Iterable

import gymnasium as gym
import numpy as np

# OBSERVATION_KWARGS: env keywords that change only what a controller observes; a saved
# agent is scored with the values it was trained with
from vibrogym.agents.directory import agent_digest, load_agent, resolve_agent_path
from vibrogym.envs.observation import OBSERVATION_KWARGS
from vibrogym.evaluation.batched import DEFAULT_BATCH_SIZE, make_batches, run_batch_safe
from vibrogym.evaluation.design_cache import DesignCache, design_key
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job
from vibrogym.errors import ParameterError
from vibrogym.scoring.episode import sample_time, score_episode, scored_signals

BACKENDS = ("process", "ray", "serial")
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def env_kwargs(job: Job) -> dict:
    """The job's env keywords: ``env_kwargs`` plus ``episode_length_s``; for a saved agent
    with the :data:`OBSERVATION_KWARGS` of its own ``env_kwargs``."""
    kwargs = dict(job.env_kwargs)
    if job.controller_spec.kind != "baseline":
        trained = load_agent(resolve_agent_path(job.controller_spec.agent_path)).env_kwargs
        kwargs.update({k: trained[k] for k in OBSERVATION_KWARGS if k in trained})
    if job.episode_length_s is not None:
        kwargs["episode_length_s"] = job.episode_length_s
    return kwargs


def make_env(job: Job):
    """The job's env: ``gymnasium.make(env_id, **env_kwargs(job))``."""
    from vibrogym.envs.catalog import check_env_id  # registers the envs in worker processes

    return gym.make(check_env_id(job.env_id, field="job env_id"), **env_kwargs(job))


def make_controller(job: Job, env, trust_agents: bool = False):
    """Design the job's baseline, or load its saved agent.

    An agent's files must still have the :func:`~vibrogym.agents.directory.agent_digest`
    the job was planned with (part of its key): a directory edited since is refused. A
    legacy (pickled) agent loads only with ``trust_agents`` (see
    :mod:`vibrogym.agents.saved_agent`).
    """
    spec = job.controller_spec
    if spec.kind == "baseline":
        from vibrogym import baselines

        return baselines.make(spec.baseline_name, env, **spec.options)
    return load_agent(check_agent_digest(spec)).controller(env, trust=trust_agents)


def check_agent_digest(spec: ControllerSpec) -> str:
    """The agent directory of ``spec``; refused when its files changed since planning."""
    path = resolve_agent_path(spec.agent_path)
    if spec.digest is not None and agent_digest(path) != spec.digest:
        raise ParameterError(
            f"agent {spec.agent!r}: its files changed since the job was "
            f"planned (digest {spec.digest}); rerun the bench to plan anew"
        )
    return path


@contextlib.contextmanager
def one_torch_thread(job: Job):
    """Torch on one intra-op thread while an agent's job runs (restored afterwards).

    An agent acts on one observation per step: its networks are far too small for threads,
    and with the cores shared by the workers torch's spinning threads made a recurrent PPO
    episode 13x slower (57 s vs 4.5 s on 2 cores, identical actions bit for bit; the same
    effect :func:`vibrogym.agents.train.train` avoids with ``torch_threads=1``)."""
    if job.controller_spec.kind == "baseline":
        yield
        return
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def _episode(job: Job, controller_factory: Callable):
    from vibrogym.rollout import rollout

    env = make_env(job)
    try:
        with one_torch_thread(job):
            controller = controller_factory(env)
            t0 = time.perf_counter()
            ep = rollout(env, controller, seed=job.seed, options=job.scenario_options or None)
            wall = time.perf_counter() - t0
        hints = env.unwrapped.evaluation_hints()
    except BaseException:
        env.close()
        raise
    return env, ep, hints, wall


@lru_cache(maxsize=64)
def _open_loop_outputs(config_json: str, job: Job):
    """Open-loop outputs of the job's env, scenario and seed (cached per worker)."""
    from vibrogym.baselines.structural import OpenLoop

    env, ep, hints, _ = _episode(job, lambda env: OpenLoop(env.action_space.shape))
    env.close()
    return scored_signals(ep, hints)[0]


#: This process's designed controllers (a worker designs each controller once per env
#: configuration; see :mod:`vibrogym.evaluation.design_cache`).
DESIGNS = DesignCache()


def cached_controller(job: Job, env, trust_agents: bool = False):
    """:func:`make_controller` through this process's :data:`DESIGNS` (an agent's files are
    checked against the job's digest every time; the digest is hashed again whenever the
    directory changed, :func:`vibrogym.agents.directory.cached`)."""
    spec = job.controller_spec
    if spec.kind != "baseline":
        check_agent_digest(spec)
    key = design_key(job.env_id, job.env_kwargs, job.episode_length_s, spec.config())
    return DESIGNS.controller(key, env, lambda e: make_controller(job, e, trust_agents))


def _play_and_score(job: Job, save_series: bool, trust_agents: bool):
    """Play the job, score it, and close its env whatever happens."""
    t0 = time.perf_counter()
    env, ep, hints, wall = _episode(job, lambda env: cached_controller(job, env, trust_agents))
    design_s = time.perf_counter() - t0 - wall
    try:
        return _score_job(job, env, ep, hints, save_series), design_s, wall
    finally:
        env.close()


def needs_open_loop(job: Job, hints) -> bool:
    """Whether the job's metrics need the open loop of its scenario and seed (the modal
    attenuations: the env publishes natural frequencies, and the job is not the open loop)."""
    return hints.mode_freqs_hz is not None and job.controller_spec.baseline != "open_loop"


def open_loop_job(job: Job) -> Job:
    """The open-loop job of ``job``'s env, scenario and seed (the attenuations' reference)."""
    return Job(
        suite=job.suite,
        env_id=job.env_id,
        scenario=job.scenario,
        controller="open_loop",
        seed=job.seed,
        scenario_options=job.scenario_options,
        episode_length_s=job.episode_length_s,
        env_kwargs=job.env_kwargs,
    )


def _score_job(job: Job, env, ep, hints, save_series: bool, y_open=None):
    """Metrics and (optionally) the time series of a played job (see :func:`run_job`), with
    the open-loop outputs ``y_open`` of its scenario and seed (computed here when needed and
    not given)."""
    y, u = scored_signals(ep, hints)
    modes = hints.mode_freqs_hz
    if y_open is None and needs_open_loop(job, hints):
        from vibrogym.schema import canonical_json

        reference = open_loop_job(job)
        y_open = _open_loop_outputs(canonical_json(reference.config()), reference)
    if y_open is not None and y_open.shape != y.shape:  # the closed loop failed early
        y_open = None
    metrics = score_episode(ep, env, y_open, hints)
    fs = 1.0 / sample_time(ep, env)
    series = None
    if save_series:
        series = {
            "outputs": y,
            "commands": u,
            "rewards": np.asarray(ep.rewards),
            "fs": np.asarray(fs),
            "mode_freqs_hz": np.asarray([] if modes is None else modes),
        }
        if y_open is not None:
            series["open_loop_outputs"] = y_open
    return metrics, series


def run_job(job: Job, save_series: bool = False, trust_agents: bool = False):
    """Play one job; return ``(metrics, series, timings)``.

    ``metrics`` is the flat dict of :func:`~vibrogym.scoring.metrics.episode_metrics`
    plus ``return`` (the episode return), ``terminated`` (1.0 if the episode ended by a
    physical failure) and the controller's numeric ``episode_info`` entries
    (``info_<name>``). ``series`` holds ``outputs``, ``commands``, ``rewards`` (and the
    open-loop outputs) when ``save_series``.
    """
    (metrics, series), design_s, wall = _play_and_score(job, save_series, trust_agents)
    return metrics, series, {"design_s": design_s, "episode_s": wall}


def exit_with_parent(parent_pid: int, poll_s: float = 0.5) -> None:
    """Worker initializer: end this worker as soon as its parent (the bench) dies.

    A worker killed with its parent would otherwise keep running (and holding memory)
    after a ``kill -9`` of the bench, blocked on a queue nobody writes to. On Linux,
    ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` has the kernel kill it at once; everywhere, a
    daemon thread checks every ``poll_s`` seconds that the parent is still
    ``parent_pid`` (an orphan is re-parented) and exits otherwise. Workers write nothing
    (the parent records results), so exiting abruptly loses nothing.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover (no libc prctl)
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)
    # Ctrl-C reaches the whole process group: the parent decides (see _run_pending), so a
    # worker finishing its batch during the grace period is not cut off by the same signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="vibrogym-parent-watch", daemon=True).start()


def _run_one(job: Job, save_series: bool, trust_agents: bool = False):
    """Worker entry point: never raises, so one failing job does not stop the run."""
    start = time.time()
    try:
        metrics, series, timings = run_job(job, save_series, trust_agents)
        return job, "done", metrics, series, timings, None, start
    except Exception as exc:  # noqa: BLE001  (recorded as a failed job with its traceback)
        return (
            job,
            "failed",
            {},
            None,
            {},
            f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}",
            start,
        )


def run_jobs(
    jobs: Iterable[Job],
    store: ResultStore,
    *,
    workers: int | None = None,
    backend: str = "process",
    save_series: bool = False,
    progress: bool = True,
    retry_failed: bool = True,
    trust_agents: bool = False,
    batch_size: int = DEFAULT_BATCH_SIZE,
    exact_agents: bool = False,
    keep_unverified: bool = True,
) -> dict[str, int]:
    """Run the jobs not yet in ``store`` and record each as it finishes.

    Parameters
    ----------
    jobs : the suite's jobs (already-finished ones are skipped).
    store : the results store (written from this process only, under its
        :meth:`~vibrogym.evaluation.store.ResultStore.writer_lock`: a second run on the
        same store is refused). Jobs carrying a ``suite_version`` register it as their
        suite's current definition first (stale rows, see :mod:`.store`).
    workers : parallel processes (default: the CPU count; 1 runs in this process).
    backend : ``"process"`` (local processes), ``"ray"`` (needs ``pip install ray``) or
        ``"serial"``.
    save_series : store the time series of each job (compressed) for plots.
    progress : show a progress bar (tqdm) on stderr.
    trust_agents : allow legacy (pickled) agents, whose loading runs their code.
    batch_size : jobs that differ only in scenario and seed play as one vector env of up to this
        many copies (:mod:`vibrogym.evaluation.batched`; default
        :data:`~vibrogym.evaluation.batched.DEFAULT_BATCH_SIZE`); 1 plays every job as its
        own episode (the per-episode runner). Each job is still one row, recorded as its
        batch finishes: an interrupted run loses at most its unfinished batches.
    exact_agents : in a batch, run an agent's network one copy at a time, as per episode
        (default: one float32 forward per step for the batch, equal to the per-episode
        rows to float32 rounding, many times faster).
    keep_unverified : count a finished row this machine cannot verify (not signed with its
        key, :mod:`.provenance`) as done; False (bench's default) recomputes it.

    Returns
    -------
    dict with counts ``total``, ``skipped`` (already done), ``done``, ``failed``.
    """
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r} is not one of {list(BACKENDS)}")
    workers = int(os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ParameterError(f"workers = {workers} must be >= 1")
    if (
        isinstance(batch_size, bool)
        or not isinstance(batch_size, (int, np.integer))
        or batch_size < 1
    ):
        raise ParameterError(
            f"batch_size = {batch_size!r} must be an integer >= 1 (1: one episode per job)"
        )
    jobs = list(jobs)
    with store.writer_lock():
        versions: dict[tuple[str, str], list[str]] = {}
        for job in jobs:
            if job.suite_version is not None:
                versions.setdefault((job.suite, job.suite_version), []).append(job.key)
        for (suite, version), keys in versions.items():
            store.register_version(suite, version, keys)
        todo = store.pending(
            jobs, retry_failed=retry_failed, series=save_series, keep_unverified=keep_unverified
        )
        return _run_pending(
            jobs,
            todo,
            store,
            workers,
            backend,
            save_series,
            progress,
            (trust_agents, bool(exact_agents)),
            int(batch_size),
        )


def _run_pending(
    jobs, todo, store, workers, backend, save_series, progress, agent_flags, batch_size
):
    """:func:`run_jobs` once the store's writer lock is held and the pending jobs known."""
    batches = make_batches(todo, batch_size)
    counts = {"total": len(jobs), "skipped": len(jobs) - len(todo), "done": 0, "failed": 0}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="bench", unit="job", dynamic_ncols=True)
    running: dict = {}  # batch id -> its label, while it plays (design and episodes)
    beat = _Heartbeat(bar, running) if bar is not None else None

    def finish(results):
        for job, status, metrics, series, timings, error, start in results:
            store.record(
                job,
                metrics,
                status=status,
                error=error,
                series=series,
                started_at=start,
                timings=timings,
            )
            counts[status] += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{job.env_id.split('/')[-1]} {job.controller} ({status})")

    try:
        _play(batches, backend, workers, save_series, agent_flags, finish, running, beat)
    except KeyboardInterrupt:
        kept = counts["done"] + counts["failed"]
        print(
            f"\ninterrupted: the {kept} job(s) finished in this run are kept in "
            f"{store.path}; the {len(todo) - kept} unfinished one(s) run when the same "
            f"command runs again",
            file=sys.stderr,
        )
        raise
    finally:
        if beat is not None:
            beat.stop()
        if bar is not None:
            bar.close()
    return counts


#: Seconds a Ctrl-C waits for the batches being played to finish (and be recorded) before
#: their workers are stopped; their jobs then rerun on the next run.
INTERRUPT_GRACE_S = 3.0


def _interrupted(pool, futures, recorded: set, finish) -> None:
    """After Ctrl-C: cancel the batches not started, record those that finish within
    :data:`INTERRUPT_GRACE_S`, stop the workers still playing (nothing half-played is
    ever recorded) and return at once instead of waiting for them."""
    for fut in futures:
        fut.cancel()
    running = [f for f in futures if f.running() or (f.done() and not f.cancelled())]
    cf.wait(running, timeout=INTERRUPT_GRACE_S)
    for fut in running:
        if fut.done() and fut not in recorded and fut.exception() is None:
            finish(fut.result())
            recorded.add(fut)
    for child in multiprocessing.active_children():  # the pool's workers
        child.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _play(batches, backend, workers, save_series, agent_flags, finish, running, beat) -> None:
    """Play the batches on the backend, calling ``finish`` with each batch's results."""
    if backend == "serial" or workers == 1 or len(batches) <= 1:
        for k, batch in enumerate(batches):
            running[k] = _batch_label(batch)
            if beat is not None:
                beat.show()
            finish(run_batch_safe(batch, save_series, *agent_flags))
            del running[k]
    elif backend == "process":
        # spawn: fresh interpreters, never forked from this process (whose BLAS/torch
        # threads would deadlock a forked child), and children of this process, so
        # they can watch it (a forkserver would be their parent, and it outlives a
        # kill -9 of this process)
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=exit_with_parent,
            initargs=(os.getpid(),),
        ) as pool:
            futures = [
                pool.submit(run_batch_safe, batch, save_series, *agent_flags) for batch in batches
            ]
            if beat is not None:  # the batches a worker has taken, shown every second
                beat.running_of = lambda: {
                    k: _batch_label(b)
                    for k, (b, f) in enumerate(zip(batches, futures))
                    if f.running()
                }
            recorded: set = set()
            try:
                for fut in cf.as_completed(futures):
                    finish(fut.result())
                    recorded.add(fut)
            except KeyboardInterrupt:
                _interrupted(pool, futures, recorded, finish)
                raise
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    else:
        _run_ray(batches, workers, save_series, agent_flags, finish)


def _batch_label(batch) -> str:
    """``"AMBSpindle-v1 hinf_amb"``: what a batch plays (its env and controller)."""
    return f"{batch[0].env_id.split('/')[-1]} {batch[0].controller}"


class _Heartbeat:
    """Redraws the progress bar every ``period_s`` seconds from a daemon thread, naming the
    batches being played, so a design that takes a minute (the AMB's H-infinity designs)
    shows as "playing AMBSpindle-v1 hinf_amb" with a growing elapsed time instead of a
    frozen line.

    ``running`` (batch id -> label) is what the serial runner plays; ``running_of`` (set by
    the process backend) reads which batches its workers have taken."""

    def __init__(self, bar, running: dict, period_s: float = 1.0):
        import threading

        self.bar, self.running, self.period_s = bar, running, float(period_s)
        self.running_of = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="vibrogym-progress", daemon=True)
        self._thread.start()

    def labels(self) -> list[str]:
        """The labels of the batches playing now (at most 3 named, then a count)."""
        now = self.running_of() if self.running_of is not None else dict(self.running)
        names = sorted(set(now.values()))
        return names[:3] + ([f"+{len(names) - 3} more"] if len(names) > 3 else [])

    def show(self) -> None:
        """Name the playing batches on the bar and redraw it."""
        labels = self.labels()
        with self._lock:
            if labels:
                self.bar.set_description_str(f"bench (playing {', '.join(labels)})", refresh=False)
            self.bar.refresh()

    def _loop(self) -> None:
        while not self._stop.wait(self.period_s):
            self.show()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def _run_ray(batches, workers, save_series, agent_flags, finish):
    try:
        import ray
    except ImportError:
        raise ParameterError("backend 'ray' needs Ray: pip install 'vibrogym[ray]'") from None
    if not ray.is_initialized():
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_batch_safe)
    pending = [remote.remote(batch, save_series, *agent_flags) for batch in batches]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        finish(ray.get(ready[0]))
