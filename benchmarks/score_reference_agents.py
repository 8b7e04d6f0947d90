"""Test-split scores of trained agents per family, beside the nominal and equal-prior designs.

For one task and the agent directories given: each agent plays every test run (scenario x
evaluation seed) of the task, in the env the bench runner would make for it (the task's env
kwargs and episode length, the agent's observation kwargs), all runs in lockstep
(:class:`vibrogym.agents.validation.ValidationSet` with ``split="test"``); its cost ratios
(LQ cost over the open loop's on the same scenario and seed) are pooled per family over the
training seeds and aggregated as on the task board (:mod:`vibrogym.evaluation.statistics`:
IQM, 95 % stratified bootstrap CI, P(improvement)). The task's reference and equal-prior
designs are played through :func:`vibrogym.evaluation.runner.run_job`, the bench's own path.
Per agent it prints the wall time and selected step (``run.json``, ``agent.json``) and the
checks (``checks.json``, :mod:`vibrogym.agents.checks`).

Usage: ``python benchmarks/score_reference_agents.py --task inverted_l_payload --store
results/tasks.sqlite DIR ...`` (the store of a ``bench --task`` run, for the tuned designs'
selections)
(writes ``--json PATH`` too when given).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from vibrogym.agents.saved_agent import SavedAgent
from vibrogym.agents.validation import ValidationSet
from vibrogym.evaluation import statistics as st
from vibrogym.evaluation.runner import OBSERVATION_KWARGS, run_job
from vibrogym.tasks import load_task
from vibrogym.evaluation.store import ResultStore
from vibrogym.tasks.jobs import task_jobs
from vibrogym.tasks.tuning import select


def baseline_ratios(task, names, open_loop: dict, selections: dict) -> dict:
    """name -> {scenario: [cost ratio per test seed]} through the bench runner (the tuned
    baselines with their ``selections``, :func:`vibrogym.tasks.tuning.select`)."""
    jobs = [
        j
        for j in task_jobs(
            task, bundled=False, available=lambda env_id: names, selections=selections
        )
        if j.controller in names
    ]
    out = {n: defaultdict(list) for n in names}
    for job in sorted(jobs, key=lambda j: (j.controller, j.scenario, j.seed)):
        cost = run_job(job)[0]["lq_cost"]
        out[job.controller][job.scenario].append(cost / open_loop[(job.scenario, job.seed)])
    return {n: dict(v) for n, v in out.items()}


def _json(path: Path, name: str):
    try:
        return json.loads((path / name).read_text())
    except (OSError, ValueError):
        return {}


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument(
        "--store",
        type=Path,
        required=True,
        help="a bench store holding the task's validation runs (the tuned "
        "reference and equal-prior designs' selections are read from it)",
    )
    p.add_argument("dirs", nargs="+", type=Path)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    task = load_task(args.task)
    families, per_agent, open_loop = defaultdict(lambda: defaultdict(list)), [], {}
    for d in args.dirs:
        agent = SavedAgent.load(d)
        obs = {k: agent.env_kwargs[k] for k in OBSERVATION_KWARGS if k in agent.env_kwargs}
        # as the bench runner makes it (runner.make_env): the task's env and the agent's
        # own observation keywords, not the task's declared learner observation
        vs = ValidationSet(
            task,
            {**task.env_kwargs, "episode_length_s": task.episode_length_s, **obs},
            split="test",
        )
        try:
            _, ratios = vs.score(agent.controller())
        finally:
            vs.close()
        for (sc, _, seed), j0 in zip(vs.runs, vs.open_loop):
            open_loop[(sc, seed)] = float(j0)
        for (sc, _, _), r in zip(vs.runs, ratios):
            families[agent.name][sc].append(float(r))
        run, checks = _json(d, "run.json"), _json(d, "checks.json")
        sel = agent.metadata.get("selection", {})
        per_agent.append(
            {
                "dir": str(d),
                "family": agent.name,
                "seed": agent.seed,
                "wall_time_s": run.get("wall_time_s"),
                "steps": agent.num_timesteps,
                "selected_step": sel.get("step"),
                "validation_score": sel.get("score"),
                "test_iqm": float(st.aggregate({"all": list(ratios)}).iqm),
                "rest_action": checks.get("rest_action"),
                "long_horizon": (checks.get("long_horizon") or {}).get("verdict"),
            }
        )
    refs = [n for n in (task.reference, task.equal_prior) if n]
    with ResultStore(args.store, readonly=True) as store:
        selections = select(task, store)
    base = baseline_ratios(task, refs, open_loop, selections)
    rows = {**{n: base[n] for n in refs}, **{f: dict(v) for f, v in families.items()}}
    print(
        "| row | training seeds | test cost_ratio IQM [95% CI] | "
        + " | ".join(f"P(better than {n})" for n in refs)
        + " |"
    )
    print("|---|---|---|" + "---|" * len(refs))
    summary = {}
    for name, runs in rows.items():
        agg = st.aggregate(runs)
        seeds = len({a["seed"] for a in per_agent if a["family"] == name}) or 1
        probs = [
            st.probability_of_improvement(runs, base[n], True) if n != name else np.nan
            for n in refs
        ]
        summary[name] = {
            "iqm": agg.iqm,
            "low": agg.low,
            "high": agg.high,
            "seeds": seeds,
            **{f"p_better_{n}": pr for n, pr in zip(refs, probs)},
        }
        cells = " | ".join("-" if np.isnan(pr) else f"{pr:.2f}" for pr in probs)
        print(f"| {name} | {seeds} | {agg.iqm:.4g} [{agg.low:.4g}, {agg.high:.4g}] | {cells} |")
    print()
    print(
        "| agent | wall time (s) | env steps | selected step | validation score | "
        "test IQM | at-rest action | long horizon |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for a in per_agent:
        rest = "-" if a["rest_action"] is None else ", ".join(f"{x:+.1e}" for x in a["rest_action"])
        print(
            f"| {a['family']}.s{a['seed']} | {a['wall_time_s']} | {a['steps']} | "
            f"{a['selected_step']} | {_g(a['validation_score'])} | {a['test_iqm']:.4g} | "
            f"{rest} | {a['long_horizon'] or 'not checked'} |"
        )
    if args.json:
        args.json.write_text(json.dumps({"rows": summary, "agents": per_agent}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
