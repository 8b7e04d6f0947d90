"""``vibrogym bench``: run a scenario suite and print its leaderboard."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from vibrogym.commands._common import (
    default_store,
    named_tasks,
    open_store,
    output_file,
    task_boards,
)
from vibrogym.errors import ParameterError


def add_parser(sub):
    from vibrogym.evaluation.batched import DEFAULT_BATCH_SIZE

    p = sub.add_parser(
        "bench",
        help="run a benchmark suite (resumable) and print the leaderboard",
        description="Run every (controller, env, scenario, seed) job of a suite, in parallel, "
        "into a SQLite results store. Rerunning the same command resumes: finished "
        "jobs are skipped. Exit code 1 if any job failed.",
    )
    p.add_argument(
        "--suite",
        default="quick",
        help="a bundled suite (see `vibrogym list`: quick, standard) or a YAML path "
        "(default: quick)",
    )
    p.add_argument(
        "--task",
        default=None,
        metavar="NAME",
        help="run a task's test split instead of a suite: a bundled task (see "
        "`vibrogym list`), a task YAML path, or 'all'; every applicable "
        "baseline, the bundled agents of its env and each --agent",
    )
    p.add_argument(
        "--store",
        default=None,
        help="results database (default: results/<suite>.sqlite, results/tasks.sqlite with --task)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="parallel worker processes (default: CPU count)"
    )
    p.add_argument("--backend", choices=["process", "ray", "serial"], default="process")
    p.add_argument(
        "--batch-size",
        type=int,
        default=DEFAULT_BATCH_SIZE,
        metavar="N",
        help="jobs that differ only in scenario and seed play as one vector env of up to "
        f"N copies (default {DEFAULT_BATCH_SIZE}; 1: one episode per job, "
        "the per-episode runner); rows are the same to rounding",
    )
    p.add_argument(
        "--exact-agents",
        action="store_true",
        help="in a batch, run an agent's network one copy at a time, as per "
        "episode (default: one float32 forward per step for the batch, "
        "rows equal to float32 rounding, 10-19x faster)",
    )
    p.add_argument(
        "--agent",
        action="append",
        default=[],
        metavar="DIR",
        help="a saved agent directory, or a submission directory runs/NAME of "
        "`train --name NAME` (every seed), to benchmark beside the baselines: "
        "its rows are <name>+<recipe>, never a bundled agent's (repeatable)",
    )
    p.add_argument(
        "--trust-agent",
        action="store_true",
        help="allow legacy agents (pickled SB3 model.zip): loading one runs its code",
    )
    p.add_argument(
        "--save-series",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="store each job's time series for plots (default: on)",
    )
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--retry-failed", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument(
        "--keep-unverified",
        action="store_true",
        help="keep finished rows this machine cannot verify (not signed with its "
        "key: another machine's, or edited) instead of recomputing them",
    )
    p.add_argument(
        "--leaderboard",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="print the suite's leaderboard (Markdown) at the end",
    )
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (also in every worker): its controllers join "
        "the suite's or task's '*' (docs/plugins.md; repeatable); a plugin "
        "that is only installed never joins a board",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help="a registered controller (e.g. an installed plugin's) that joins the "
        "suite's or task's '*' on the envs it applies to (repeatable)",
    )
    return p


def suite_jobs(suite_name: str, agents: list[str]):
    """The suite's jobs with every saved agent added to the entries of its env (a legacy,
    pickled agent is refused by the preflight, :func:`~vibrogym.evaluation.preflight.check_jobs`,
    unless ``--trust-agent``)."""
    import gymnasium as gym

    import vibrogym  # noqa: F401
    from vibrogym import baselines
    from vibrogym.evaluation.suites import expand, load_suite

    suite = load_suite(
        suite_name,
        env_ids=[e for e in gym.registry if e.startswith("vibrogym/")],
        controllers=baselines.available(),
    )
    jobs = expand(suite, available=baselines.available)
    if importlib.util.find_spec("stable_baselines3") is None:
        agent_jobs = [j for j in jobs if j.controller_spec.kind == "agent"]
        if agent_jobs or agents:
            print(
                f"note: skipping {len(agent_jobs)} agent jobs: stable-baselines3 is not "
                f"installed (pip install 'vibrogym[rl]')",
                file=sys.stderr,
            )
        return suite, [j for j in jobs if j.controller_spec.kind != "agent"]
    if agents:
        jobs += _agent_jobs(suite, jobs, agents)
    return suite, jobs


def check_named(names, env_ids, where: str) -> None:
    """Refuse a ``--controller NAME`` that applies to none of ``env_ids`` (the envs of
    ``where``): it would join no board. Names the envs it applies to."""
    from vibrogym import baselines

    for name in names:
        if not any(name in baselines.available(e) for e in env_ids):
            envs = baselines.describe()[name].env_ids
            raise ParameterError(
                f"--controller {name!r} applies to none of the envs of "
                f"{where} (it applies to "
                f"{'every env' if envs is None else list(envs)})"
            )


def print_failed(store, suite: str) -> None:
    """One line per failed job of ``suite``: its identity and the first line of its error."""
    for row in store.rows(suite=suite, status="failed"):
        first = (row.error or "").splitlines()[0] if row.error else "?"
        print(
            f"  failed: {row.env_id} / {row.scenario} / {row.controller} / seed {row.seed}: {first}"
        )


def report_recomputed(store, keep_unverified: bool) -> None:
    """One stderr note per damaged row, and one for the unverified rows, that this bench
    recomputes when the jobs are still planned (:mod:`vibrogym.evaluation.provenance`)."""
    from vibrogym.evaluation.store import DamagedRow

    damaged: list[DamagedRow] = []
    rows = store.rows(status=None, damaged=damaged)
    for row in damaged:
        print(f"note: recomputing damaged {row}", file=sys.stderr)
    unverified = [r for r in rows if not r.verified]
    if unverified and not keep_unverified and store.can_sign:
        print(
            f"note: recomputing the planned jobs among {len(unverified)} unverified row(s) "
            f"(not signed with this machine's key; --keep-unverified keeps them)",
            file=sys.stderr,
        )


def run_tasks(args) -> int:
    """``bench --task``: per task, first the tuning grids on the validation split
    (:mod:`vibrogym.tasks.tuning`), then the test split with the selected options (and the
    as-published rows), into one store; then the task leaderboards.

    Each ``--agent`` runs on the tasks of its env (an agent no task can run is an error).
    A grid point whose design fails is out of the selection (listed, not an error); a
    failed test job is (exit code 1)."""
    from vibrogym.agents.directory import load_agent
    from vibrogym.evaluation import task_board
    from vibrogym.evaluation.preflight import check_jobs
    from vibrogym.evaluation.runner import run_jobs
    from vibrogym.tasks import TaskError
    from vibrogym.tasks.jobs import agent_jobs, task_jobs
    from vibrogym.tasks.tuning import select, selection_summary, validation_jobs

    from vibrogym.agents.submission import agent_dirs

    tasks = named_tasks(args.task)
    agent_env = {str(d): load_agent(d).env_id for path in args.agent for d in agent_dirs(path)}
    for path, env_id in agent_env.items():
        if not any(t.env_id == env_id for t in tasks):
            raise TaskError(
                f"--agent {path!r} is an agent for {env_id}, which no task of "
                f"--task {args.task!r} runs"
            )
    store_path = output_file(args.store or default_store("tasks"), "--store")
    tuning = {task.suite_name: validation_jobs(task) for task in tasks}
    # every agent and grid point checked before any job runs (the tuned test jobs follow
    # from the validation runs; their options are grid points checked here)
    agents = [
        j
        for task in tasks
        for j in agent_jobs(task, [p for p, e in agent_env.items() if e == task.env_id])
    ]
    check_named(args.controller, {t.env_id for t in tasks}, f"--task {args.task!r}")
    check_jobs([j for js in tuning.values() for j in js] + agents, args.trust_agent)
    run = dict(
        workers=args.workers,
        backend=args.backend,
        progress=args.progress,
        retry_failed=args.retry_failed,
        batch_size=args.batch_size,
        exact_agents=args.exact_agents,
        keep_unverified=args.keep_unverified,
    )
    failed = 0
    with open_store(store_path, must_exist=False) as store:
        report_recomputed(store, args.keep_unverified)
        for task in tasks:
            jobs = tuning[task.suite_name]
            if not jobs:
                continue
            counts = run_jobs(jobs, store, save_series=False, **run)
            print(
                f"task {task.suite_name} validation (tuning grids): {counts['total']} jobs, "
                f"{counts['skipped']} already done, {counts['done']} run, "
                f"{counts['failed']} failed (those grid points are out)"
            )
            _print_out_of_selection(store, jobs)
        for task in tasks:
            selections = select(task, store)
            for line in selection_summary(selections):
                print(f"  selected on validation: {line}")
            jobs = task_jobs(
                task, [p for p, e in agent_env.items() if e == task.env_id], selections=selections
            )
            check_jobs(jobs, args.trust_agent)
            counts = run_jobs(
                jobs, store, save_series=args.save_series, trust_agents=args.trust_agent, **run
            )
            print(
                f"task {task.suite_name}: {counts['total']} jobs, {counts['skipped']} "
                f"already done, {counts['done']} run, {counts['failed']} failed -> {store_path}"
            )
            failed += counts["failed"]
            if counts["failed"]:
                print_failed(store, task.suite_name)
        if args.leaderboard:
            print()
            print(task_board.to_markdown(task_boards(tasks, store)))
    return 1 if failed else 0


def _print_out_of_selection(store, jobs) -> None:
    """One line per grid point of ``jobs`` with failed validation runs (out of the selection):
    its label, options, how many runs failed and the first line of the first error."""
    keys = {j.key: j for j in jobs}
    failed: dict[str, list] = {}
    for row in store.rows(suite=jobs[0].suite, status="failed"):
        if row.key in keys:
            failed.setdefault(row.controller, []).append(row)
    for label, rows in sorted(failed.items()):
        spec = next(j.controller_spec for j in jobs if j.controller == label)
        opts = {k: v for k, v in spec.options.items() if k != "prior"}
        first = (rows[0].error or "?").splitlines()[0]
        print(f"  out of the selection: {label} {opts}: {len(rows)} runs failed ({first})")


def _agent_jobs(suite, jobs, agents: list[str]):
    """Jobs of the ``--agent`` directories (agent or submission directories,
    :func:`~vibrogym.agents.submission.agent_dirs`) on every entry of their env, each
    labelled by its submission (``<name>+<recipe>.s<seed>``, a bundled agent
    ``<family>.s<seed>``: :class:`~vibrogym.agents.submission.Submission`); refuses an agent
    whose env is not in the suite or whose label is already taken or a baseline's name
    (it would be mistaken for that controller's row)."""
    from vibrogym import baselines
    from vibrogym.agents.directory import load_agent
    from vibrogym.evaluation.suites import ControllerSpec, Job, SuiteError
    from vibrogym.schema import valid_label

    from vibrogym.agents.submission import agent_dirs, submission

    out: list[Job] = []
    taken: dict[str, set[str]] = {}  # env id -> the controller labels of its jobs
    for j in jobs:
        taken.setdefault(j.env_id, set()).add(j.controller)
    for path in [d for a in agents for d in agent_dirs(a)]:
        agent = load_agent(path)
        label = submission(path, agent.metadata).label
        envs = [e for e in suite.entries if e.env_id == agent.env_id]
        if not envs:
            raise SuiteError(
                f"--agent {str(path)!r} is an agent for {agent.env_id}, which suite "
                f"{suite.name!r} does not run (its envs: "
                f"{sorted({e.env_id for e in suite.entries})})"
            )
        if not valid_label(label):
            raise SuiteError(
                f"--agent {str(path)!r}: its name {label!r} is not a valid "
                f"label (letters, digits, _ . + -, starting with a letter); set "
                f'"name" in its agent.json'
            )
        if label in taken.setdefault(agent.env_id, set()) | set(baselines.available(agent.env_id)):
            raise SuiteError(
                f"--agent {str(path)!r}: the label {label!r} is already a "
                f"controller of suite {suite.name!r} on {agent.env_id} (the same "
                f"submission and seed given twice?)"
            )
        taken[agent.env_id].add(label)
        spec = ControllerSpec(label=label, agent=str(Path(path).resolve())).with_digest()
        version = jobs[0].suite_version if jobs else None
        for entry in envs:
            for sc in entry.scenarios:
                for seed in entry.seeds:
                    out.append(
                        Job(
                            suite=suite.name,
                            env_id=entry.env_id,
                            scenario=sc.name,
                            controller=label,
                            seed=seed,
                            scenario_options=sc.options,
                            controller_spec=spec,
                            episode_length_s=sc.episode_length_s or entry.episode_length_s,
                            env_kwargs=entry.env_kwargs,
                            suite_version=version,
                        )
                    )
    return out


def run(args) -> int:
    from vibrogym.baselines.registry import load_plugin, select
    from vibrogym.evaluation.leaderboard import build_tables, to_markdown
    from vibrogym.evaluation.preflight import check_jobs
    from vibrogym.evaluation.runner import run_jobs

    for module in args.plugin:
        load_plugin(module)
    for name in args.controller:
        try:
            select(name)
        except ParameterError as exc:
            raise ParameterError(f"--controller: {exc}") from None
    if args.task is not None:
        return run_tasks(args)
    suite, jobs = suite_jobs(args.suite, args.agent)
    check_named(args.controller, {e.env_id for e in suite.entries}, f"suite {suite.name!r}")
    store_path = output_file(args.store or default_store(suite.name), "--store")
    # every env kwarg, scenario option and controller before any job runs
    check_jobs(jobs, args.trust_agent)
    with open_store(store_path, must_exist=False) as store:
        report_recomputed(store, args.keep_unverified)
        counts = run_jobs(
            jobs,
            store,
            workers=args.workers,
            backend=args.backend,
            save_series=args.save_series,
            progress=args.progress,
            retry_failed=args.retry_failed,
            trust_agents=args.trust_agent,
            batch_size=args.batch_size,
            exact_agents=args.exact_agents,
            keep_unverified=args.keep_unverified,
        )
        print(
            f"suite {suite.name}: {counts['total']} jobs, {counts['skipped']} already done, "
            f"{counts['done']} run, {counts['failed']} failed -> {store_path}"
        )
        if counts["failed"]:
            print_failed(store, suite.name)
        if args.leaderboard:
            print()
            print(to_markdown(build_tables(store, suite=suite.name)))
    return 1 if counts["failed"] else 0
