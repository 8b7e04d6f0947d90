"""``vibrogym bench``: run a scenario suite and print its leaderboard."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from vibrogym.commands._common import default_store, open_store, output_file


def add_parser(sub):
    p = sub.add_parser(
        "bench", help="run a benchmark suite (resumable) and print the leaderboard",
        description="Run every (controller, env, scenario, seed) job of a suite, in parallel, "
                    "into a SQLite results store. Rerunning the same command resumes: finished "
                    "jobs are skipped. Exit code 1 if any job failed.")
    p.add_argument("--suite", default="quick",
                   help="a bundled suite (see `vibrogym list`: quick, standard) or a YAML path "
                        "(default: quick)")
    p.add_argument("--store", default=None, help="results database (default: results/<suite>.sqlite)")
    p.add_argument("--workers", type=int, default=None, help="parallel worker processes (default: CPU count)")
    p.add_argument("--backend", choices=["process", "ray", "serial"], default="process")
    p.add_argument("--agent", action="append", default=[], metavar="DIR",
                   help="a saved agent directory to benchmark beside the baselines (repeatable)")
    p.add_argument("--save-series", action=argparse.BooleanOptionalAction, default=True,
                   help="store each job's time series for plots (default: on)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--retry-failed", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--leaderboard", action=argparse.BooleanOptionalAction, default=True,
                   help="print the suite's leaderboard (Markdown) at the end")
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                   help="import MODULE first (also in every worker): it registers controllers "
                        "of your own that the suite may name (docs/plugins.md; repeatable)")
    return p


def suite_jobs(suite_name: str, agents: list[str]):
    """The suite's jobs with every saved agent added to the entries of its env."""
    import gymnasium as gym

    import vibrogym  # noqa: F401
    from vibrogym import baselines
    from vibrogym.evaluation.suites import ControllerSpec, Job, expand, load_suite

    suite = load_suite(suite_name, env_ids=[e for e in gym.registry if e.startswith("vibrogym/")],
                       controllers=baselines.available())
    jobs = expand(suite, available=baselines.available)
    if importlib.util.find_spec("stable_baselines3") is None:
        agent_jobs = [j for j in jobs if j.controller_spec.kind == "agent"]
        if agent_jobs or agents:
            print(f"note: skipping {len(agent_jobs)} agent jobs: stable-baselines3 is not "
                  f"installed (pip install 'vibrogym[rl]')", file=sys.stderr)
        return suite, [j for j in jobs if j.controller_spec.kind != "agent"]
    if agents:
        from vibrogym.agents.saved_agent import SavedAgent

        for path in agents:
            agent = SavedAgent.load(path)
            label = Path(path).resolve().name
            spec = ControllerSpec(label=label, agent=str(Path(path).resolve()))
            for entry in suite.entries:
                if entry.env_id != agent.env_id:
                    continue
                for sc in entry.scenarios:
                    for seed in entry.seeds:
                        jobs.append(Job(suite=suite.name, env_id=entry.env_id, scenario=sc.name,
                                        controller=label, seed=seed, scenario_options=sc.options,
                                        controller_spec=spec,
                                        episode_length_s=sc.episode_length_s or entry.episode_length_s,
                                        env_kwargs=entry.env_kwargs))
    return suite, jobs


def run(args) -> int:
    from vibrogym.baselines import load_plugin
    from vibrogym.evaluation.leaderboard import build_tables, to_markdown
    from vibrogym.evaluation.preflight import check_jobs
    from vibrogym.evaluation.runner import run_jobs

    for module in args.plugin:
        load_plugin(module)
    suite, jobs = suite_jobs(args.suite, args.agent)
    store_path = output_file(args.store or default_store(suite.name), "--store")
    check_jobs(jobs)  # every env kwarg, scenario option and controller before any job runs
    with open_store(store_path, must_exist=False) as store:
        counts = run_jobs(jobs, store, workers=args.workers, backend=args.backend,
                          save_series=args.save_series, progress=args.progress,
                          retry_failed=args.retry_failed)
        print(f"suite {suite.name}: {counts['total']} jobs, {counts['skipped']} already done, "
              f"{counts['done']} run, {counts['failed']} failed -> {store_path}")
        if counts["failed"]:
            for row in store.rows(suite=suite.name, status="failed"):
                first = (row.error or "").splitlines()[0] if row.error else "?"
                print(f"  failed: {row.env_id} / {row.scenario} / {row.controller} / seed {row.seed}: {first}")
        if args.leaderboard:
            print()
            print(to_markdown(build_tables(store, suite=suite.name)))
    return 1 if counts["failed"] else 0
