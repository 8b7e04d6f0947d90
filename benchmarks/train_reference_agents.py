"""Train the reference agents of a plan (``benchmarks/reference_agents.yml``), resumably.

Every (task, family, seed) of the plan is trained with :func:`vibrogym.agents.train.train`
on the task's training distribution, selected on its validation runs
(:mod:`vibrogym.agents.validation`), one run after another, into
``<output>/<task>/<family>.s<seed>/``. A run whose directory holds ``agent.json`` and
``learning_curve.json`` is finished and skipped; an unfinished one is trained afresh. Each
run's wall time goes to ``run.json`` in its directory and to ``<output>/runs.json``.
Several processes may run the same plan at once (e.g. one per core): each claims a run
before training it (``<family>.s<seed>.claim``, created exclusively, holding its PID) and
skips runs claimed by a live process; a claim left by a dead process is taken over.

Usage: ``nice -n 10 python benchmarks/train_reference_agents.py [--plan PATH] [--only TASK ...]``
"""

from __future__ import annotations

import argparse
import json
import os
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


def claim(d: Path) -> Path | None:
    """Claim run ``d`` for this process: the claim file's path, or None if a live process
    holds it. The file is created with ``O_EXCL``, so two processes never both get it."""
    path = d.with_name(d.name + ".claim")
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                os.kill(int(path.read_text() or "0"), 0)
                return None  # held by a live process
            except (ValueError, ProcessLookupError, FileNotFoundError):
                path.unlink(missing_ok=True)  # stale: its process is gone
                continue
            except PermissionError:
                return None
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return path
    return None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plan", type=Path, default=ROOT / "benchmarks" / "reference_agents.yml")
    p.add_argument("--only", nargs="+", default=None, metavar="TASK",
                   help="train these tasks' entries only")
    args = p.parse_args(argv)
    plan = yaml.safe_load(args.plan.read_text())
    out_root = ROOT / plan.get("output", "runs/reference")
    log = out_root / "runs.json"
    for entry in plan["runs"]:
        if args.only and entry["task"] not in args.only:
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
            held = claim(d)
            if held is None or finished(d):
                if held is not None:
                    held.unlink()
                print(f"skipping {d.relative_to(ROOT)}: another process trains it", flush=True)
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
            # the log is rebuilt from every run's run.json (other processes' runs included)
            done = [json.loads(f.read_text()) for f in sorted(out_root.glob("*/*/run.json"))]
            log.write_text(json.dumps(done, indent=1) + "\n")
            print(json.dumps(row), flush=True)
            held.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main())
