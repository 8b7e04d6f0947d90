"""Simulation speed of the vibrogym envs against Gymnasium's CartPole and the numpy roofline.

Measures, in one process and one run (so the ratios compare like with like on a noisy
machine), for every env in :data:`vibrogym.envs.ENV_IDS`:

* the single-env ``step`` with the default ``gym.make`` wrappers, against CartPole-v1
  measured in the same rounds, and the real-time factor (simulated seconds per second);
* the native vector env at N = 1, 64, 1024, 8192 copies, against Gymnasium's
  ``CartPoleVectorEnv``, a ``SyncVectorEnv`` of the same env (up to ``--sync-max`` copies),
  and the roofline: the bare batched update ``x @ Ad.T + u @ Bd.T`` for the same state size,
  input size and dtype (float64).

Actions are drawn before timing. Each measurement is repeated ``--repeats`` times, the rounds
of the compared candidates interleaved, and the median is reported. Vector rounds cover at
least one noise block (256 steps, :data:`vibrogym.envs.batched.NOISE_BLOCK_STEPS`) so the
periodic refill of the noise buffers is included in the averages.

The whole set runs twice, in subprocesses: with the environment's OpenBLAS threading as it is
(OpenBLAS uses all cores by default) and with ``OPENBLAS_NUM_THREADS=1``.

Usage::

    python benchmarks/env_throughput.py                                # print the tables
    python benchmarks/env_throughput.py --markdown docs/performance.md # and write the doc
    python benchmarks/env_throughput.py --quick                        # fewer rounds

Ratios are "times faster": > 1 means the vibrogym side is faster; "% roofline" is the
roofline's time divided by the env's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

SIZES = (1, 64, 1024, 8192)
BLOCK = 256  # steps of one noise block


def _median_rounds(fns: dict, repeats: int) -> dict:
    """Median seconds of each callable over ``repeats`` interleaved rounds."""
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def _single_loop(env, actions):
    def run():
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
    return run


def _vector_loop(env, actions):
    def run():
        for a in actions:
            env.step(a)
    return run


def _state_dim(core) -> int:
    dim = getattr(core, "state_dim", None)
    return int(dim) if dim is not None else int(core.x.shape[-1])


def measure(env_ids, repeats: int, steps: int, sync_max: int) -> dict:
    """All measurements of one process (see the module docstring)."""
    import gymnasium as gym
    import numpy as np
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    import vibrogym  # noqa: F401  (registers the envs)

    rng = np.random.default_rng(0)
    out = {"single": {}, "vector": {}}

    cart = gym.make("CartPole-v1")
    cart.reset(seed=0)
    cart_actions = [int(a) for a in rng.integers(0, 2, steps)]
    for env_id in env_ids:
        env = gym.make(env_id)
        env.reset(seed=0)
        m = env.action_space.shape
        actions = list(rng.uniform(-1, 1, (steps,) + m).astype(np.float32))
        env.step(actions[0])  # the passive checker's first-step checks are not timed
        cart.step(cart_actions[0])
        t = _median_rounds({"env": _single_loop(env, actions),
                            "cart": _single_loop(cart, cart_actions)}, repeats)
        dt = env.unwrapped.dt
        out["single"][env_id] = {"env_us": t["env"] / steps * 1e6, "cartpole_us": t["cart"] / steps * 1e6,
                                 "dt": dt, "state_dim": _state_dim(env.unwrapped.core)}

    for env_id in env_ids:
        rows = []
        for n in SIZES:
            venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
            venv.reset(seed=0)
            nx, m = _state_dim(venv.core), venv.single_action_space.shape[0]
            k = BLOCK * max(1, int(np.ceil(steps / BLOCK / n)))  # whole noise blocks
            acts = rng.uniform(-1, 1, (k, n, m)).astype(np.float32)
            cvec = CartPoleVectorEnv(num_envs=n)
            cvec.reset(seed=0)
            cacts = rng.integers(0, 2, (k, n))
            x, u = rng.standard_normal((n, nx)), rng.standard_normal((n, m))
            Ad, Bd = rng.standard_normal((nx, nx)) / nx, rng.standard_normal((nx, m))

            def roofline(k=k, x=x, u=u, Ad=Ad, Bd=Bd):
                for _ in range(k):
                    x @ Ad.T + u @ Bd.T
            fns = {"native": _vector_loop(venv, acts), "cartpole_vec": _vector_loop(cvec, cacts),
                   "roofline": roofline}
            sync_k = 0
            if n <= sync_max:
                sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
                sync.reset(seed=0)
                sync_k = max(4, min(k, steps // n))
                fns["sync"] = _vector_loop(sync, acts[:sync_k])
            t = _median_rounds(fns, repeats)
            row = {"N": n, "state_dim": nx,
                   "native_us": t["native"] / k * 1e6, "cartpole_vec_us": t["cartpole_vec"] / k * 1e6,
                   "roofline_us": t["roofline"] / k * 1e6,
                   "sync_us": t["sync"] / sync_k * 1e6 if sync_k else None}
            rows.append(row)
            venv.close()
            cvec.close()
            if sync_k:
                sync.close()
        out["vector"][env_id] = rows
    return out


# -- reporting -----------------------------------------------------------------------------
def _fmt(v, spec=".2f"):
    return "–" if v is None else format(v, spec)


def tables(label: str, res: dict) -> str:
    """Markdown tables of one measurement set."""
    lines = [f"### {label}", "",
             "Single env, `gym.make` default wrappers (ratio = CartPole-v1 time / env time, "
             "target >= 1; real-time factor = simulated s per wall-clock s):", "",
             "| env | state dim | us/step | CartPole-v1 us/step | ratio | real-time factor |",
             "|---|---|---|---|---|---|"]
    for env_id, r in res["single"].items():
        lines.append(f"| {env_id} | {r['state_dim']} | {r['env_us']:.1f} | {r['cartpole_us']:.1f} | "
                     f"{r['cartpole_us'] / r['env_us']:.2f} | {r['dt'] / (r['env_us'] * 1e-6):.0f} |")
    lines += ["", "Native vector env (M env-steps/s; % roofline = roofline time / env time, "
              "target >= 50 % at N = 1024; x Sync = SyncVectorEnv time / native time, target >= 20):",
              "", "| env | N | native M steps/s | roofline M steps/s | % roofline | CartPoleVectorEnv "
              "M steps/s | x CartPoleVectorEnv | x SyncVectorEnv |", "|---|---|---|---|---|---|---|---|"]
    for env_id, rows in res["vector"].items():
        for r in rows:
            n = r["N"]
            lines.append(
                f"| {env_id} | {n} | {n / r['native_us']:.3f} | {n / r['roofline_us']:.3f} | "
                f"{100 * r['roofline_us'] / r['native_us']:.0f} % | {n / r['cartpole_vec_us']:.3f} | "
                f"{r['cartpole_vec_us'] / r['native_us']:.2f} | "
                f"{_fmt(r['sync_us'] / r['native_us'] if r['sync_us'] else None, '.1f')} |")
    return "\n".join(lines) + "\n"


def _run_child(threads: str | None, args) -> dict:
    env = dict(os.environ)
    if threads is None:
        env.pop("OPENBLAS_NUM_THREADS", None)
    else:
        env["OPENBLAS_NUM_THREADS"] = threads
    cmd = [sys.executable, __file__, "--child", "--repeats", str(args.repeats), "--steps",
           str(args.steps), "--sync-max", str(args.sync_max), "--envs", *args.envs]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--markdown", metavar="PATH", help="write the results page (docs/performance.md)")
    p.add_argument("--repeats", type=int, default=7, help="rounds per measurement (median)")
    p.add_argument("--steps", type=int, default=4000, help="single-env steps per round")
    p.add_argument("--sync-max", type=int, default=1024, help="largest N timed as SyncVectorEnv")
    p.add_argument("--quick", action="store_true", help="3 rounds of 1000 steps")
    p.add_argument("--envs", nargs="*", default=None, help="env ids (default: all registered)")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.quick:
        args.repeats, args.steps = 3, 1000
    if args.envs is None:
        from vibrogym.envs import ENV_IDS
        args.envs = list(ENV_IDS)
    if args.child:
        print(json.dumps(measure(args.envs, args.repeats, args.steps, args.sync_max)))
        return
    sets = [("OpenBLAS threads: default (unset)", None), ("OPENBLAS_NUM_THREADS=1", "1")]
    text = []
    for label, threads in sets:
        res = _run_child(threads, args)
        text.append(tables(label, res))
        print(text[-1], flush=True)
    if args.markdown:
        import numpy as np
        header = (PAGE_HEAD.format(cmd="python benchmarks/env_throughput.py --markdown " + args.markdown,
                                   machine=f"{platform.processor() or platform.machine()}, "
                                           f"{os.cpu_count()} cores, Python {platform.python_version()}, "
                                           f"numpy {np.__version__}",
                                   when=time.strftime("%Y-%m-%d"),
                                   repeats=args.repeats, steps=args.steps))
        with open(args.markdown, "w") as f:
            f.write(header + "\n" + "\n".join(text) + PAGE_TAIL)


PAGE_HEAD = """# Simulation speed

Regenerate this page with `{cmd}` (takes a few minutes; see `benchmarks/README.md`).
Machine: {machine}; run on {when}; {repeats} rounds, {steps} single-env steps per round,
medians. The numbers are from a shared 2-core machine with other jobs running: compare
ratios within one run, not absolute times across runs.
"""

PAGE_TAIL = """
## Notes

* **OpenBLAS threads: use `OPENBLAS_NUM_THREADS=1`** (the recommended default). Both
  settings are measured. With the small state sizes of these envs (tens of states) a matrix
  product is too small to split across threads; on the shared 2-core machine one thread was
  as fast or faster at every N, and with other processes competing the default threading
  collapsed at N = 8192 (see the tables). vibrogym does not change the threading itself (it
  cannot once numpy is imported): set the variable before starting Python.
* **What bounds the vector envs.** Each copy consumes its own seeded generator (so copy `i` of
  a vector env equals the single env seeded `seed + i`): drawing the standard normals costs
  about as much as the roofline's matrix products for the inverted-L (3 normals per copy-step
  for a 12-state model), which caps the attainable share of the roofline below 100 %.
* **Fast paths** (see the docstrings): `check_action` tests in-range actions in one pass;
  `NoiseStreams.draw` returns a slice when all copies read the same block position; the cores
  write into preallocated buffers and skip the excitation bookkeeping on event-free steps;
  the single env builds its `info` from `BatchedCore.info_copy`. All of them keep the seeded
  trajectories bit for bit.
"""


if __name__ == "__main__":
    main()
