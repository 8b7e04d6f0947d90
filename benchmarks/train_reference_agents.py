"""Train the reference agents of a plan (``benchmarks/reference_agents.yml``), resumably.

Every (task, family, seed) of the plan is trained with :func:`vibrogym.agents.train.train`
on the task's training distribution, selected on its validation runs
(:mod:`vibrogym.agents.validation`), one run after another, into
``<output>/<task>/<family>.s<seed>/``. A run whose directory holds ``agent.json`` and
``learning_curve.json`` is finished and skipped; an unfinished one is trained afresh. Each
run's wall time goes to ``run.json`` in its directory and to ``<output>/runs.json``.

Usage: ``nice -n 10 python benchmarks/train_reference_agents.py [--plan PATH] [--only TASK]``
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import yaml

from vibrogym.agents.hyperparams import CONFIG_DIR, from_dict, load_config, parse_number
from vibrogym.agents.train import EvalSettings, train
from vibrogym.agents.validation import CURVE_FILE
from vibrogym.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]


def finished(d: Path) -> bool:
    return (d / "agent.json").is_file() and (d / CURVE_FILE).is_file()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plan", type=Path, default=ROOT / "benchmarks" / "reference_agents.yml")
    p.add_argument("--only", default=None, help="train this task's entries only")
    args = p.parse_args(argv)
    plan = yaml.safe_load(args.plan.read_text())
    out_root = ROOT / plan.get("output", "runs/reference")
    log = out_root / "runs.json"
    for entry in plan["runs"]:
        if args.only and entry["task"] != args.only:
            continue
        task = load_task(entry["task"])
        config = load_config(entry["algo"], task.env_id, CONFIG_DIR / entry["config"])
        steps = int(parse_number("steps", entry["steps"], integer=True, low=1))
        block = {**config.to_dict(), **entry.get("overrides", {}), "n_timesteps": steps}
        config = from_dict(config.algo, config.env_id, block, config.source)
        for seed in entry["seeds"]:
            d = out_root / task.name / f"{entry['family']}.s{seed}"
            if finished(d):
                continue
            if d.exists():
                shutil.rmtree(d)
            print(f"training {d.relative_to(ROOT)} ({steps} steps)", flush=True)
            t0 = time.perf_counter()
            res = train(config, d, seed=int(seed), progress=False, checkpoint_freq=0,
                        eval_settings=EvalSettings(seed=0, freq=int(entry["eval_freq"]),
                                                   scenario=dict(task.validation.scenarios[0].options)),
                        name=entry["family"], task=task)
            wall = time.perf_counter() - t0
            sel = res.agent.metadata["selection"]
            row = {"dir": str(d.relative_to(ROOT)), "task": task.name, "family": entry["family"],
                   "algo": entry["algo"], "seed": int(seed), "steps": res.num_timesteps,
                   "wall_time_s": round(wall, 1), "selected_step": sel["step"],
                   "validation_score": sel["score"]}
            (d / "run.json").write_text(json.dumps(row, indent=1) + "\n")
            # re-read: another plan (e.g. --only TASK on the other core) may have logged runs
            done = json.loads(log.read_text()) if log.is_file() else []
            done = [r for r in done if r["dir"] != row["dir"]] + [row]
            log.write_text(json.dumps(done, indent=1) + "\n")
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
