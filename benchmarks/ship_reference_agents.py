"""Check trained agents and copy those that pass into ``vibrogym/reference_agents/``.

For every agent directory given (e.g. ``runs/reference/inverted_l_payload/ppo.s1``):
:func:`vibrogym.agents.checks.check_agent` measures the deployed policy's at-rest action
and its long-horizon verdict and writes ``checks.json`` into the directory. An agent with
``max |a_rest|`` above 2 % of the action range is **refused** (not copied; exit code 1). One
that destabilises over the long horizon is refused too unless ``--allow-unstable`` (then it
is shipped with its ``checks.json`` and the task board flags it). A shipped agent holds
``agent.json``, ``policy.safetensors``, ``vecnormalize.npz``, ``config.yml``,
``learning_curve.json``, ``checks.json`` and ``evaluations.json`` (from ``logs/``), in
``vibrogym/reference_agents/<family>-<task>-s<seed>/``.

Usage: ``python benchmarks/ship_reference_agents.py [--allow-unstable] [--dry-run] DIR ...``
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from vibrogym.agents.checks import CHECKS_FILE, check_agent
from vibrogym.agents.saved_agent import SavedAgent
from vibrogym.agents.validation import CURVE_FILE
from vibrogym.tasks import load_task
from vibrogym.tasks.jobs import REFERENCE_AGENTS

FILES = (
    "agent.json",
    "policy.safetensors",
    "vecnormalize.npz",
    "config.yml",
    CURVE_FILE,
    CHECKS_FILE,
)


def shipped_name(agent: SavedAgent) -> str:
    task = (agent.metadata.get("evaluation") or {}).get("task", "").rsplit("-v", 1)[0]
    return f"{agent.name}-{task}-s{agent.seed}"


def trained_on(agent: SavedAgent):
    """The task ``agent`` trained on (``agent.json["evaluation"]["task"]``, ``<name>-v<k>``:
    the bundled task ``<name>``), or None."""
    task = (agent.metadata.get("evaluation") or {}).get("task")
    return load_task(task.rsplit("-v", 1)[0]) if task else None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("--allow-unstable", action="store_true")
    p.add_argument("--dry-run", action="store_true", help="check only, copy nothing")
    args = p.parse_args(argv)
    refused = 0
    for d in args.dirs:
        agent = SavedAgent.load(d)
        res = check_agent(d, task=trained_on(agent), write=True)
        lh = res["long_horizon"]["verdict"]
        rest = ", ".join(f"{x:+.4f}" for x in res["rest_action"])
        ok = res["rest_ok"] and (res["stable"] or args.allow_unstable)
        print(
            f"{d}: at rest [{rest}] ({'ok' if res['rest_ok'] else 'REFUSED'}); {lh}"
            f" -> {'ship' if ok else 'refused'}",
            flush=True,
        )
        if not ok:
            refused += 1
            continue
        if args.dry_run:
            continue
        dest = REFERENCE_AGENTS / shipped_name(agent)
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        for name in FILES:
            if (d / name).is_file():
                shutil.copy2(d / name, dest / name)
        shutil.copy2(d / "logs" / "evaluations.json", dest / "evaluations.json")
        json.loads((dest / "agent.json").read_text())  # copied intact
    return 1 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
