"""Wall time of a benchmark run: batched or per episode, with and without the design cache,
or against a revision.

Runs every job of the chosen tasks' test splits (``vibrogym bench --task``'s jobs: the
baselines, the bounds and the bundled agents) or of a suite (``--suite``) into fresh
temporary stores, in alternating rounds in this one invocation so both candidates see the
same machine load, and prints the wall times, their ratio and whether both stored the same
metrics for every job:

* default: the design cache switched off (``VIBROGYM_DESIGN_CACHE=0``: every job designs
  its controller anew, the behaviour before :mod:`vibrogym.evaluation.design_cache`)
  against switched on; the metrics must be equal bit for bit (the cache must not change a
  result);
* ``--batched``: the per-episode runner (``bench --batch-size 1``: every job its own
  episode) against the batched one (the default: the seeds of a controller and scenario
  as one vector env, :mod:`vibrogym.evaluation.batched`); the metrics agree to rounding,
  and the largest relative difference per controller is listed (docs/performance.md);
* ``--against REV``: the code of git revision ``REV`` (checked out into a temporary
  worktree and imported through ``PYTHONPATH``, same interpreter and packages) against the
  working tree; the controllers whose metrics differ are listed with their largest
  relative difference. Each tree first plays the quick suite once (numba compiles its
  kernels into the tree's cache; not timed).

Usage::

    python benchmarks/bench_wall_time.py                          # all tasks, 2 workers
    python benchmarks/bench_wall_time.py --task inverted_l_impulse --workers 1
    python benchmarks/bench_wall_time.py --suite standard --against 80a4c53
    python benchmarks/bench_wall_time.py --task all --batched
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vibrogym.evaluation.store import ResultStore


def run_bench(
    target: list[str],
    workers: int,
    store: Path,
    env: dict | None = None,
    extra: tuple[str, ...] = (),
) -> float:
    """Seconds of one ``vibrogym bench`` run of ``target`` (``["--task", T]`` or
    ``["--suite", S]``) into ``store`` (a subprocess with the environment ``env``, started
    in its ``PYTHONPATH`` tree if it names one: ``python -m`` puts the working directory
    first on the path; ``extra``: more bench arguments)."""
    cmd = [
        sys.executable,
        "-m",
        "vibrogym.cli",
        "bench",
        *target,
        "--store",
        str(store),
        "--workers",
        str(workers),
        "--no-progress",
        "--no-leaderboard",
        "--no-save-series",
        *extra,
    ]
    t0 = time.perf_counter()
    subprocess.run(
        cmd,
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        cwd=(env or {}).get("PYTHONPATH") or None,
    )
    return time.perf_counter() - t0


def stored_metrics(store: Path) -> dict[tuple, tuple[str, dict]]:
    """``{(suite, env, scenario, controller, seed): (controller, metrics)}`` of a store (not
    by job key: an agent's key holds its directory, which differs between two trees)."""
    with ResultStore(store, readonly=True) as s:
        return {
            (r.suite, r.env_id, r.scenario, r.controller, r.seed): (r.controller, r.metrics)
            for r in s.rows()
        }


def _same(x, y) -> bool:
    return x == y or (
        isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)
    )


def differences(a: dict, b: dict) -> dict[str, float]:
    """``{controller: largest relative difference of a metric}`` over the jobs of ``a`` and
    ``b`` whose metrics are not equal (NaN equals NaN; inf for a missing job or key)."""
    out: dict[str, float] = {}
    for key in a.keys() | b.keys():
        if key not in a or key not in b:
            ctl = (a.get(key) or b.get(key))[0]
            out[ctl] = math.inf
            continue
        ctl, ma = a[key]
        mb = b[key][1]
        for name in ma.keys() | mb.keys():
            x, y = ma.get(name), mb.get(name)
            if _same(x, y):
                continue
            try:
                rel = abs(x - y) / max(abs(x), 1e-300)
            except TypeError:
                rel = math.inf
            out[ctl] = max(out.get(ctl, 0.0), rel)
    return out


def _worktree(rev: str, where: Path) -> Path:
    """A detached git worktree of ``rev`` at ``where`` (removed by :func:`_drop_worktree`)."""
    subprocess.run(
        ["git", "worktree", "add", "--detach", str(where), rev],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return where


def _drop_worktree(where: Path) -> None:
    subprocess.run(
        ["git", "worktree", "remove", "--force", str(where)],
        check=False,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    what = ap.add_mutually_exclusive_group()
    what.add_argument("--task", default=None, help="a bundled task or 'all' (the default)")
    what.add_argument("--suite", default=None, help="a bundled suite (e.g. standard)")
    how = ap.add_mutually_exclusive_group()
    how.add_argument(
        "--against",
        metavar="REV",
        default=None,
        help="time the code of git revision REV against the working tree",
    )
    how.add_argument(
        "--batched",
        action="store_true",
        help="time the per-episode runner (--batch-size 1) against the batched",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--keep",
        metavar="DIR",
        default=None,
        help="copy each candidate's store of the last round into DIR",
    )
    ap.add_argument("--rounds", type=int, default=1, help="alternating rounds per candidate")
    args = ap.parse_args(argv)
    target = ["--suite", args.suite] if args.suite else ["--task", args.task or "all"]
    extra = {}
    with tempfile.TemporaryDirectory() as tmp:
        if args.batched:
            candidates = {"per-episode": dict(os.environ), "batched": dict(os.environ)}
            extra = {"per-episode": ("--batch-size", "1")}
        elif args.against:
            tree = _worktree(args.against, Path(tmp) / "tree")
            old_env = dict(os.environ, PYTHONPATH=str(tree))
            candidates = {f"revision {args.against}": old_env, "working tree": dict(os.environ)}
        else:
            candidates = {
                "without cache": dict(os.environ, VIBROGYM_DESIGN_CACHE="0"),
                "with cache": dict(os.environ, VIBROGYM_DESIGN_CACHE="32"),
            }
        try:
            if args.against:  # compile each tree's numba kernels once, untimed
                for name, env in candidates.items():
                    run_bench(
                        ["--suite", "quick"],
                        args.workers,
                        Path(tmp) / f"warm-{len(name)}.sqlite",
                        env,
                    )
            times = {name: [] for name in candidates}
            metrics = {}
            for r in range(args.rounds):
                for i, (name, env) in enumerate(candidates.items()):
                    store = Path(tmp) / f"run{i}-{r}.sqlite"
                    times[name].append(
                        run_bench(target, args.workers, store, env, extra.get(name, ()))
                    )
                    metrics[name] = stored_metrics(store)
                    if args.keep and r == args.rounds - 1:
                        Path(args.keep).mkdir(parents=True, exist_ok=True)
                        shutil.copyfile(
                            store, Path(args.keep) / (name.replace(" ", "_") + ".sqlite")
                        )
        finally:
            if args.against:
                _drop_worktree(Path(tmp) / "tree")
    (first, t_first), (second, t_second) = ((k, min(v)) for k, v in times.items())
    diff = differences(metrics[first], metrics[second])
    print(
        json.dumps(
            {
                "target": " ".join(target),
                "workers": args.workers,
                "jobs": len(metrics[second]),
                f"wall_s {first}": round(t_first, 1),
                f"wall_s {second}": round(t_second, 1),
                "speedup": round(t_first / t_second, 2),
                "identical_metrics": not diff,
                "largest relative difference": max(diff.values(), default=0.0),
                "differing controllers (largest relative difference)": {
                    k: float(f"{v:.2g}") for k, v in sorted(diff.items())
                },
            },
            indent=2,
        )
    )
    return 0 if (args.against or args.batched or not diff) else 1


if __name__ == "__main__":
    sys.exit(main())
