"""Wall time of the protocol's test splits with and without the runner's design cache.

Runs every job of the chosen tasks' test splits (``vibrogym bench --task``'s jobs: the
baselines, the bounds and the bundled agents) into a fresh temporary store, once with the
design cache switched off (``VIBROGYM_DESIGN_CACHE=0``: every job designs its controller
anew, the behaviour before :mod:`vibrogym.evaluation.design_cache`) and once with it, in
alternating rounds in this one invocation so both see the same machine load. Prints the wall
times, their ratio, and checks that both runs stored the same metrics for every job (bit for
bit: the cache must not change a result).

Usage::

    python benchmarks/bench_wall_time.py                          # all tasks, 2 workers
    python benchmarks/bench_wall_time.py --task inverted_l_impulse --workers 1
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vibrogym.evaluation.store import ResultStore


def run_bench(task: str, workers: int, store: Path, cache: bool) -> float:
    """Seconds of one ``vibrogym bench --task`` run into ``store`` (a subprocess)."""
    env = dict(os.environ, VIBROGYM_DESIGN_CACHE="32" if cache else "0")
    cmd = [sys.executable, "-m", "vibrogym.cli", "bench", "--task", task, "--store", str(store),
           "--workers", str(workers), "--no-progress", "--no-leaderboard", "--no-save-series"]
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def stored_metrics(store: Path) -> dict[str, dict]:
    """``{job key: metrics}`` of a store."""
    with ResultStore(store, readonly=True) as s:
        return {r.key: r.metrics for r in s.rows()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="all", help="a bundled task or 'all' (default)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=1, help="alternating rounds per mode")
    args = ap.parse_args(argv)
    times: dict[bool, list[float]] = {False: [], True: []}
    metrics: dict[bool, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for cache in (False, True):
                store = Path(tmp) / f"{'cache' if cache else 'nocache'}-{r}.sqlite"
                times[cache].append(run_bench(args.task, args.workers, store, cache))
                metrics[cache] = stored_metrics(store)
    before, after = min(times[False]), min(times[True])
    same = metrics[False] == metrics[True]
    print(json.dumps({"task": args.task, "workers": args.workers, "jobs": len(metrics[True]),
                      "wall_s_without_cache": round(before, 1),
                      "wall_s_with_cache": round(after, 1),
                      "speedup": round(before / after, 2),
                      "identical_metrics": same}, indent=2))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
