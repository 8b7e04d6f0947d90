"""Env-steps per second of the torch backend on a GPU (or the CPU) against the numpy env.

For each linear env and N = 1024, 16 384, 65 536 copies, in one process, interleaved rounds
(median of ``--repeats``):

* ``numpy``: the numpy vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``);
* ``torch``: the torch backend on ``--device`` (default ``cuda`` when available, else ``cpu``),
  actions a tensor on the device, no gradient;
* ``torch+grad``: the same with actions that require grad and one ``backward()`` of the
  summed rewards per round (``--steps`` steps: back-propagation through the whole round),
  then ``detach()`` (the truncated-BPTT cut of ``docs/backends.md``).

Prints env-steps/s and the ratios ``torch / numpy`` (> 1: the torch backend is faster). CUDA
timings synchronise the device before reading the clock.

Usage::

    python benchmarks/torch_gpu_throughput.py                 # cuda if available
    python benchmarks/torch_gpu_throughput.py --device cpu --sizes 1024 --steps 64
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch

import vibrogym  # noqa: F401  (registers the envs)
from env_throughput import median_rounds  # the sibling script (benchmarks/ on sys.path)
from vibrogym.envs import catalog

SIZES = (1024, 16384, 65536)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _rounds(env_id: str, n: int, device: torch.device, steps: int, repeats: int) -> dict:
    kw = dict(vectorization_mode="vector_entry_point", episode_length_s=1000.0)
    vn = gym.make_vec(env_id, n, **kw)
    vt = gym.make_vec(env_id, n, backend="torch", device=str(device), **kw)
    vn.reset(seed=0)
    vt.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-0.5, 0.5, (steps,) + vn.action_space.shape)
    acts_t = torch.as_tensor(acts, device=device)

    def numpy_round():
        for a in acts:
            vn.step(a)

    def torch_round():
        with torch.no_grad():
            for a in acts_t:
                vt.step(a)
        _sync(device)

    def grad_round():
        a = acts_t.clone().requires_grad_(True)
        total = 0.0
        for k in range(steps):
            _, r, *_ = vt.step(a[k])
            total = total + r.sum()
        total.backward()
        vt.unwrapped.detach()
        _sync(device)

    fns = {"numpy": numpy_round, "torch": torch_round, "torch+grad": grad_round}
    for f in fns.values():  # warm-up (allocations, kernels, caches)
        f()
    return {k: n * steps / t for k, t in median_rounds(fns, repeats).items()}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    p.add_argument("--steps", type=int, default=256, help="steps per round")
    p.add_argument("--repeats", type=int, default=5, help="rounds per measurement (median)")
    p.add_argument("--envs", nargs="*", default=sorted(catalog.env_ids(linear=True)))
    p.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1, like OPENBLAS_NUM_THREADS=1 runs: on a "
        "loaded machine more threads spin and cost milliseconds per product)",
    )
    args = p.parse_args(argv)
    torch.set_num_threads(args.torch_threads)
    device = torch.device(args.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    print(
        f"torch {torch.__version__}, device {device} ({name}), {args.steps} steps per round, "
        f"median of {args.repeats}; M env-steps/s"
    )
    print(
        f"{'env':24s} {'N':>6s} {'numpy':>8s} {'torch':>8s} {'+grad':>8s} "
        f"{'torch/np':>9s} {'grad/np':>8s}"
    )
    for env_id in args.envs:
        for n in args.sizes:
            r = _rounds(env_id, n, device, args.steps, args.repeats)
            print(
                f"{env_id.split('/')[1]:24s} {n:6d} {r['numpy'] / 1e6:8.2f} "
                f"{r['torch'] / 1e6:8.2f} {r['torch+grad'] / 1e6:8.2f} "
                f"{r['torch'] / r['numpy']:9.2f} {r['torch+grad'] / r['numpy']:8.2f}"
            )


if __name__ == "__main__":
    main()
