"""The env's share of a training run's wall time (stable-baselines3 through vibrogym's VecEnv).

Trains an agent with :func:`vibrogym.agents.train.train` (the shipped config of the algorithm,
on a protocol task's training distribution when ``--task`` is given) for a short budget and
measures, with the native vector env's ``step`` / ``reset`` and the SB3 adapter's
``step_wait`` / ``reset`` wrapped in timers:

* ``native env``: time inside the native vector env (physics, noise, observations,
  autoreset, scenario draws);
* ``adapter``: time inside :class:`~vibrogym.agents.sb3_vec_env.VibroVecEnv` (the native env
  plus SB3's per-copy info dicts);
* ``total``: the whole ``train`` call (SB3's rollouts and gradient updates, evaluations,
  checkpoints).

Both timers run in the same process and the same run, so the shares compare like with like
on a noisy machine. Usage::

    python benchmarks/training_env_share.py                        # PPO, inverted_l_payload
    python benchmarks/training_env_share.py --algo sac --steps 5000
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import defaultdict

import gymnasium as gym

from vibrogym.agents import sb3_vec_env
from vibrogym.agents.hyperparams import load_config
from vibrogym.agents.train import train
from vibrogym.tasks import load_task


def _timed(fn, totals: dict, key: str):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - t0

    return wrapper


def measure(algo: str, task_name: str | None, steps: int, env_id: str) -> dict:
    """Seconds in the native env, in the adapter and in the whole run (see the docstring)."""
    totals: dict[str, float] = defaultdict(float)
    task = load_task(task_name) if task_name else None
    env_id = task.env_id if task is not None else env_id
    original = sb3_vec_env.make_native_vec_env

    def make_timed(*args, **kwargs) -> gym.vector.VectorEnv:
        venv = original(*args, **kwargs)
        venv.step = _timed(venv.step, totals, "native_env_s")
        venv.reset = _timed(venv.reset, totals, "native_env_s")
        return venv

    cls = sb3_vec_env.VibroVecEnv
    saved = cls.step_wait, cls.reset
    cls.step_wait = _timed(cls.step_wait, totals, "adapter_s")
    cls.reset = _timed(cls.reset, totals, "adapter_s")
    sb3_vec_env.make_native_vec_env = make_timed
    try:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            train(
                load_config(algo, env_id), out, seed=0, total_steps=steps, progress=False, task=task
            )
            totals["total_s"] = time.perf_counter() - t0
    finally:
        cls.step_wait, cls.reset = saved
        sb3_vec_env.make_native_vec_env = original
    return {
        "algo": algo,
        "task": task_name,
        "env_id": env_id,
        "env_steps": steps,
        **{k: round(v, 2) for k, v in totals.items()},
        "native_env_share": round(totals["native_env_s"] / totals["total_s"], 4),
        "adapter_share": round(totals["adapter_s"] / totals["total_s"], 4),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="ppo", choices=("ppo", "recurrent_ppo", "sac", "td3"))
    ap.add_argument(
        "--task",
        default="inverted_l_payload",
        help="a bundled task ('' for the env's default scenario)",
    )
    ap.add_argument("--env-id", default="vibrogym/InvertedL-v1", help="without --task")
    ap.add_argument("--steps", type=int, default=32768, help="training budget (env steps)")
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.algo, args.task or None, args.steps, args.env_id), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
