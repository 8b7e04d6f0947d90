"""Check a list of jobs before any of them runs.

A benchmark that fails on its last job after an hour, because a suite names an unknown
baseline or misspells a scenario option, wastes the hour. :func:`check_jobs` does what the
runner would do up to the design, once per distinct configuration, in this process:

* every env with its ``env_kwargs`` and episode length (``gymnasium.make``: the env
  validates its keyword arguments), and the episode's steps at most
  :data:`MAX_EPISODE_STEPS` (an AMB episode of 3600 s at 20 kHz, within the env's own
  ranges, is 7.2e7 steps whose series exhaust memory after a minute);
* at most :data:`MAX_JOBS` jobs in one run;
* every scenario's options (``env.reset(seed=..., options=...)``: the env validates them);
* every baseline: registered, applies to the env, takes the given options
  (:func:`vibrogym.baselines.check`; the option *values* are checked by the design itself);
* every saved agent: an agent directory (:meth:`~vibrogym.agents.saved_agent.SavedAgent.load`,
  metadata only: nothing is unpickled) trained on the job's env, and not a legacy (pickled)
  agent unless ``trust_agents`` (:class:`~vibrogym.agents.saved_agent.UntrustedAgentError`),
  checked before its env is made (an agent's env keywords need not exist on another env).

Errors are :class:`~vibrogym.evaluation.suites.SuiteError` naming the job's env, scenario
and controller. Designing the controllers is left to the jobs (some take minutes).
"""

from __future__ import annotations

from typing import Iterable

from vibrogym.errors import VibrogymError
from vibrogym.evaluation.store import MAX_SERIES_SAMPLES
from vibrogym.evaluation.suites import Job, SuiteError
from vibrogym.schema import canonical_json

__all__ = ["MAX_EPISODE_STEPS", "MAX_JOBS", "check_jobs"]

#: Most control steps one benchmark episode may have (the results store keeps at most
#: :data:`vibrogym.evaluation.store.MAX_SERIES_SAMPLES` samples per series; the longest
#: bundled episode has 25,000).
MAX_EPISODE_STEPS = MAX_SERIES_SAMPLES
#: Most jobs one benchmark run may plan (the bundled tasks plan ~2,100 with their grids).
MAX_JOBS = 1_000_000


def _where(job: Job, what: str = "") -> str:
    return f"{job.env_id} / {job.scenario} / {job.controller}{what}"


def _check_baseline(job: Job, env) -> None:
    from vibrogym import baselines

    spec = job.controller_spec
    baselines.check(spec.baseline_name, env, spec.options)


def _check_agent(job: Job, trust_agents: bool) -> None:
    """A legacy agent without the opt-in, or one trained on another env, is refused before
    its job's env is made (the agent's env keywords may not exist on the job's env)."""
    from vibrogym.agents.directory import load_agent, resolve_agent_path

    spec = job.controller_spec

    agent = load_agent(resolve_agent_path(spec.agent_path))
    if agent.is_legacy and not trust_agents:
        from vibrogym.agents.saved_agent import UntrustedAgentError

        raise UntrustedAgentError(agent.legacy_message())
    if agent.env_id != job.env_id:
        raise SuiteError(f"agent {spec.agent!r} was trained on {agent.env_id}, not {job.env_id}")


def check_jobs(jobs: Iterable[Job], trust_agents: bool = False) -> None:
    """Raise :class:`~vibrogym.evaluation.suites.SuiteError` for the first job whose env,
    scenario options or controller would fail before its episode starts (see the module
    docstring); each distinct env configuration is made once."""
    from vibrogym.evaluation.runner import make_env

    jobs = list(jobs)
    if len(jobs) > MAX_JOBS:
        raise SuiteError(
            f"{len(jobs)} jobs planned, more than the {MAX_JOBS} one run may "
            f"play (fewer seeds, scenarios or controllers)"
        )
    groups: dict[str, list[Job]] = {}
    for job in jobs:
        key = canonical_json([job.env_id, job.env_kwargs, job.episode_length_s])
        groups.setdefault(key, []).append(job)
    for group in groups.values():
        first = group[0]
        agents: dict[str | None, Job] = {}  # agent directory -> its first job
        for job in group:
            if job.controller_spec.kind != "baseline":
                agents.setdefault(job.controller_spec.agent, job)
        for job in agents.values():
            try:
                _check_agent(job, trust_agents)
            except VibrogymError as exc:
                raise SuiteError(f"{_where(job)}: {exc}") from exc
        try:
            env = make_env(first)
        except VibrogymError as exc:
            raise SuiteError(f"{_where(first, ' (env_kwargs)')}: {exc}") from exc
        steps = env.unwrapped.episode_steps
        if steps > MAX_EPISODE_STEPS:
            env.close()
            raise SuiteError(
                f"{_where(first)}: an episode of {steps} control steps "
                f"(episode_length_s x control_rate_hz) is more than the "
                f"{MAX_EPISODE_STEPS} a benchmark job may play"
            )
        try:
            scenarios, controllers = set(), set()
            for job in group:
                options = canonical_json(job.scenario_options)
                if options not in scenarios:
                    scenarios.add(options)
                    try:
                        env.reset(seed=job.seed, options=job.scenario_options or None)
                    except VibrogymError as exc:
                        raise SuiteError(f"{_where(job, ' (scenario options)')}: {exc}") from exc
                ctrl = canonical_json(job.controller_spec.config())
                if job.controller_spec.kind == "baseline" and ctrl not in controllers:
                    controllers.add(ctrl)
                    try:
                        _check_baseline(job, env)
                    except VibrogymError as exc:
                        raise SuiteError(f"{_where(job)}: {exc}") from exc
        finally:
            env.close()
