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

The whole set runs three times, in subprocesses: with the environment's OpenBLAS threading
as it is (OpenBLAS uses all cores by default), with ``OPENBLAS_NUM_THREADS=1``, and with
``OPENBLAS_NUM_THREADS=1 VIBROGYM_NUMBA=0`` (the numpy fallback of the compiled single-env
kernels of :mod:`vibrogym.envs.fast`, i.e. an install without the ``fast`` extra).

At N = 1024 the native vector env is also timed noise-free (the env's sensor noise set to 0,
so no normals are drawn: :meth:`vibrogym.envs.batched.BatchedCore.noise_widths`), which
separates the simulator's own cost from drawing the per-copy seeded noise; the linear envs
are also timed there in float32 (``dtype="float32"``, against a float32 roofline) and on the
torch backend on the CPU (``backend="torch"``, when torch is installed; see
``docs/backends.md``). Two floors besides the roofline: "% work", the env's own bare matrix
products (:func:`_work_roofline`), and the time of drawing its per-copy noise alone
(:func:`_noise_loop`).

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
from pathlib import Path

from vibrogym.envs import catalog

SIZES = (1, 64, 1024, 8192)
BLOCK = 256  # steps of one noise block
NOISE_FREE_N = 1024
#: Envs whose random benchmark actions end episodes early (touchdown) are also timed with
#: zero actions (the AMB levitates under its internal controller): the label suffix.
STEADY = {"vibrogym/AMBSpindle-v1": " (zero action, no touchdown)"}
#: Keyword arguments that switch an env's measurement noise off (noise-free rows): the
#: shared config field of every env (vibrogym.envs.config).
NOISE_OFF = {"sensor_noise_std": 0.0}
#: The linear envs: also timed in float32 and on the torch backend (CPU) at N = 1024.
LINEAR = catalog.env_ids(linear=True)
#: Row variants at N = 1024 -> the env keyword arguments that make them.
VARIANTS = {
    None: lambda env_id: {},
    "noise-free": lambda env_id: NOISE_OFF,
    "float32": lambda env_id: {"dtype": "float32"},
    "torch-cpu": lambda env_id: {"backend": "torch", "device": "cpu"},
}


def _variants(env_id: str) -> list[tuple[int, str | None]]:
    """``(N, variant)`` of the vector rows of ``env_id`` (plain rows at every size)."""
    rows = [(n, None) for n in SIZES]
    extra = ["noise-free"]
    if env_id in LINEAR:
        extra.append("float32")
        try:
            import torch  # noqa: F401

            extra.append("torch-cpu")
        except ImportError:
            pass
    at = SIZES.index(NOISE_FREE_N) + 1
    return rows[:at] + [(NOISE_FREE_N, v) for v in extra] + rows[at:]


def median_rounds(fns: dict, repeats: int) -> dict:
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


def _work_roofline(core, k: int, rng):
    """The bare numpy products one step of ``core`` performs, same shapes, preallocated
    outputs (the arithmetic floor of the env, where the plain roofline is not): the stacked
    product ``M' [a; f; x]`` of a linear core, or the AMB's sub-steps (per sub-step the
    magnet-coordinate product ``P' s`` and the propagator product ``Mz' z``)."""
    import numpy as np

    n = core.num_envs
    if hasattr(core, "_MT"):  # StackedLinearCore: (out rows, in rows) @ (in rows, n)
        shapes = [core._MT.shape]
    else:
        sim = core.sim
        shapes = [sim._PT.shape, sim._shared_T[0].shape] * sim.substeps
    dt = getattr(core, "dtype", np.float64)
    mats = [
        (
            (rng.standard_normal(sh) / sh[1]).astype(dt),
            rng.standard_normal((sh[1], n)).astype(dt),
            np.empty((sh[0], n), dt),
        )
        for sh in shapes
    ]

    def run():
        for _ in range(k):
            for M, z, out in mats:
                np.matmul(M, z, out=out)

    return run


def _noise_loop(venv, k: int):
    """Drawing the vector env's per-copy seeded noise alone (its widths, its generators)."""
    import numpy as np
    from vibrogym.envs.batched import NoiseStreams

    n = venv.num_envs
    streams = NoiseStreams(n, venv.core.noise_dim)
    streams.assign(
        np.arange(n),
        [np.random.default_rng(i) for i in range(n)],
        venv.core.noise_widths(np.arange(n)),
    )

    def run():
        for _ in range(k):
            streams.draw()

    return run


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
        t = median_rounds(
            {"env": _single_loop(env, actions), "cart": _single_loop(cart, cart_actions)}, repeats
        )
        dt = env.unwrapped.dt
        out["single"][env_id] = {
            "env_us": t["env"] / steps * 1e6,
            "cartpole_us": t["cart"] / steps * 1e6,
            "dt": dt,
            "state_dim": _state_dim(env.unwrapped.core),
        }
        if env_id in STEADY:  # also without the resets that random actions provoke
            env.reset(seed=0)
            zeros = [np.zeros(m, dtype=np.float32)] * steps
            t = median_rounds(
                {"env": _single_loop(env, zeros), "cart": _single_loop(cart, cart_actions)}, repeats
            )
            out["single"][env_id + STEADY[env_id]] = {
                "env_us": t["env"] / steps * 1e6,
                "cartpole_us": t["cart"] / steps * 1e6,
                "dt": dt,
                "state_dim": _state_dim(env.unwrapped.core),
            }

    for env_id in env_ids:
        rows = []
        for n, variant in _variants(env_id):
            kwargs = VARIANTS[variant](env_id)
            venv = gym.make_vec(
                env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs
            )
            venv.reset(seed=0)
            core = getattr(venv.core, "host", venv.core)  # the torch core wraps a numpy one
            nx, m = _state_dim(core), venv.single_action_space.shape[0]
            k = BLOCK * max(1, int(np.ceil(steps / BLOCK / n)))  # whole noise blocks
            acts = rng.uniform(-1, 1, (k, n, m)).astype(np.float32)
            if variant == "torch-cpu":  # actions as a policy on the device would give them
                import torch

                acts = [torch.from_numpy(a) for a in acts]
            cvec = CartPoleVectorEnv(num_envs=n)
            cvec.reset(seed=0)
            cacts = rng.integers(0, 2, (k, n))
            dtype = getattr(core, "dtype", np.float64)  # the roofline in the env's precision
            x, u = (
                rng.standard_normal((n, nx)).astype(dtype),
                rng.standard_normal((n, m)).astype(dtype),
            )
            Ad = (rng.standard_normal((nx, nx)) / nx).astype(dtype)
            Bd = rng.standard_normal((nx, m)).astype(dtype)

            def roofline(k=k, x=x, u=u, Ad=Ad, Bd=Bd):
                for _ in range(k):
                    x @ Ad.T + u @ Bd.T

            fns = {
                "native": _vector_loop(venv, acts),
                "cartpole_vec": _vector_loop(cvec, cacts),
                "roofline": roofline,
                "work": _work_roofline(core, k, rng),
                "noise": _noise_loop(venv, k),
            }
            sync_k = 0
            if n <= sync_max and variant is None:
                sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
                sync.reset(seed=0)
                sync_k = max(4, min(k, steps // n))
                fns["sync"] = _vector_loop(sync, acts[:sync_k])
            t = median_rounds(fns, repeats)
            row = {
                "N": n,
                "state_dim": nx,
                "variant": variant,
                "native_us": t["native"] / k * 1e6,
                "cartpole_vec_us": t["cartpole_vec"] / k * 1e6,
                "roofline_us": t["roofline"] / k * 1e6,
                "work_us": t["work"] / k * 1e6,
                "noise_us": t["noise"] / k * 1e6,
                "sync_us": t["sync"] / sync_k * 1e6 if sync_k else None,
            }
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
    lines = [
        f"### {label}",
        "",
        "Single env, `gym.make` default wrappers (ratio = CartPole-v1 time / env time, "
        "target >= 1; real-time factor = simulated s per wall-clock s):",
        "",
        "| env | state dim | us/step | CartPole-v1 us/step | ratio | real-time factor |",
        "|---|---|---|---|---|---|",
    ]
    for env_id, r in res["single"].items():
        lines.append(
            f"| {env_id} | {r['state_dim']} | {r['env_us']:.1f} | {r['cartpole_us']:.1f} | "
            f"{r['cartpole_us'] / r['env_us']:.2f} | {r['dt'] / (r['env_us'] * 1e-6):.0f} |"
        )
    lines += [
        "",
        "Native vector env (M env-steps/s; % roofline = roofline time / env time, "
        "target >= 50 % at N = 1024; % work = the env's own bare products "
        "(`_work_roofline`) / env time; noise % = drawing the per-copy noise alone / roofline "
        "time; x Sync = SyncVectorEnv time / native time, target >= 20):",
        "",
        "| env | N | native M steps/s | roofline M steps/s | % roofline | % work | noise % "
        "of roofline | CartPoleVectorEnv M steps/s | x CartPoleVectorEnv | x SyncVectorEnv |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env_id, rows in res["vector"].items():
        for r in rows:
            n = r["N"]
            label = f"{n} ({r['variant']})" if r.get("variant") else f"{n}"
            lines.append(
                f"| {env_id} | {label} | {n / r['native_us']:.3f} | {n / r['roofline_us']:.3f} | "
                f"{100 * r['roofline_us'] / r['native_us']:.0f} % | "
                f"{100 * r['work_us'] / r['native_us']:.0f} % | "
                f"{100 * r['noise_us'] / r['roofline_us']:.0f} % | {n / r['cartpole_vec_us']:.3f} | "
                f"{r['cartpole_vec_us'] / r['native_us']:.2f} | "
                f"{_fmt(r['sync_us'] / r['native_us'] if r['sync_us'] else None, '.1f')} |"
            )
    return "\n".join(lines) + "\n"


#: Single-env targets of issue 9: ratio to CartPole-v1, or a real-time factor (AMB).
SINGLE_TARGET = {
    "vibrogym/AMBSpindle-v1": ("real-time factor", 50.0),
    "vibrogym/AMBSpindle-v1" + STEADY["vibrogym/AMBSpindle-v1"]: ("real-time factor", 50.0),
}


def targets(label: str, res: dict) -> str:
    """The issue-9 targets, met or missed, from one measurement set (a Markdown table)."""
    lines = [f"### Targets ({label})", "", "| env | target | measured | met |", "|---|---|---|---|"]
    for env_id, r in res["single"].items():
        kind, goal = SINGLE_TARGET.get(env_id, ("x CartPole-v1 (single env)", 1.0))
        value = (
            r["dt"] / (r["env_us"] * 1e-6)
            if kind == "real-time factor"
            else r["cartpole_us"] / r["env_us"]
        )
        lines.append(
            f"| {env_id} | {kind} >= {goal:g} | {value:.2f} | {'yes' if value >= goal else 'no'} |"
        )
    for env_id, rows in res["vector"].items():
        for r in rows:
            if r["N"] != 1024 or r.get("variant") not in (None, "float32"):
                continue
            share = r["roofline_us"] / r["native_us"]
            what = env_id + (
                f" ({r['variant']}, vs a {r['variant']} roofline)" if r.get("variant") else ""
            )
            lines.append(
                f"| {what} | % roofline at N = 1024 >= 50 % | {100 * share:.0f} % | "
                f"{'yes' if share >= 0.5 else 'no'} |"
            )
            if r["sync_us"]:
                x = r["sync_us"] / r["native_us"]
                lines.append(
                    f"| {env_id} | x SyncVectorEnv at N = 1024 >= 20 | {x:.1f} | "
                    f"{'yes' if x >= 20 else 'no'} |"
                )
    return "\n".join(lines) + "\n"


def _run_child(threads: str | None, args, numba: bool = True) -> dict:
    env = dict(os.environ)
    if threads is None:
        env.pop("OPENBLAS_NUM_THREADS", None)
    else:
        env["OPENBLAS_NUM_THREADS"] = threads
    env.pop("VIBROGYM_NUMBA", None)
    if not numba:
        env["VIBROGYM_NUMBA"] = "0"
    cmd = [
        sys.executable,
        __file__,
        "--child",
        "--repeats",
        str(args.repeats),
        "--steps",
        str(args.steps),
        "--sync-max",
        str(args.sync_max),
        "--envs",
        *args.envs,
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--markdown", metavar="PATH", help="write the results page (docs/performance.md)"
    )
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
    sets = [
        ("OpenBLAS threads: default (unset)", None, True),
        ("OPENBLAS_NUM_THREADS=1", "1", True),
        ("OPENBLAS_NUM_THREADS=1, numpy only (VIBROGYM_NUMBA=0: no `fast` extra)", "1", False),
    ]
    text, summary = [], []
    for label, threads, numba in sets:
        res = _run_child(threads, args, numba)
        text.append(tables(label, res))
        print(text[-1], flush=True)
        if threads == "1":
            summary.append(targets(label, res))
            print(summary[-1], flush=True)
    if args.markdown:
        import numpy as np

        header = PAGE_HEAD.format(
            cmd="python benchmarks/env_throughput.py --markdown " + args.markdown,
            machine=f"{platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {np.__version__}, numba {_numba_version()}",
            when=time.strftime("%Y-%m-%d"),
            repeats=args.repeats,
            steps=args.steps,
        )
        notes = _kept_notes(args.markdown)  # (read before the page is rewritten)
        Path(args.markdown).write_text(
            header
            + "\n## Targets\n\n"
            + "\n".join(summary)
            + "\n## Measurements\n\n"
            + "\n".join(text)
            + notes
        )


def _kept_notes(path: str) -> str:
    """The hand-written part of an existing page: everything from its ``## Notes`` heading
    on (the notes explain the tables and record measurements made by other scripts), or
    an empty ``## Notes`` section for a new page."""
    try:
        old = Path(path).read_text()
    except FileNotFoundError:
        old = ""
    at = old.find("\n## Notes")
    return old[at:] if at >= 0 else "\n## Notes\n\n(none yet)\n"


def _numba_version() -> str:
    try:
        import numba
    except ImportError:
        return "not installed"
    return numba.__version__


PAGE_HEAD = """# Simulation speed

Regenerate this page with `{cmd}` (takes a few minutes; see `benchmarks/README.md`).
Machine: {machine}; run on {when}; {repeats} rounds, {steps} single-env steps per round,
medians. The numbers are from a shared 2-core machine with other jobs running: compare
ratios within one run, not absolute times across runs.
"""


if __name__ == "__main__":
    main()
