"""What a counter-based noise generator would buy the vector envs (issue 17), measured.

The vector envs give every copy its own seeded numpy generator (PCG64) so that copy ``i``
equals the single env seeded ``seed + i``, and draw each copy's normals in 256-step blocks
(:class:`vibrogym.envs.batched.NoiseStreams`). The issue proposes a counter-based generator
keyed by (seed, copy) and indexed by step, drawn for all copies at once. This script
measures that proposal before anyone changes the noise streams (which changes every seeded
trajectory and needs an env version bump):

* ``philox_raw``: Philox4x64-10 (Salmon et al., "Parallel random numbers: as easy as 1, 2,
  3", SC 2011), the algorithm of numpy's :class:`numpy.random.Philox`, compiled with numba
  over all copies at once: copy ``c`` at step ``t`` evaluates the bijection on counter
  ``t`` under its own key. Checked here bit for bit against numpy's own ``Philox`` stream
  (``--check``); numpy's generator buffers the four 64-bit words of one counter value, so
  the two agree word for word.
* ``philox_normals``: those words turned into standard normals by the Box-Muller transform
  (two 53-bit uniforms -> two normals; branch-free, so the loop over copies stays a plain
  loop; numpy's ziggurat rejects and re-draws, which a counter-indexed scheme cannot do
  without a variable number of words per step).
* ``pcg64_blocks``: today's scheme, one ``standard_normal((block, width))`` call per copy
  every ``block`` steps, as :class:`~vibrogym.envs.batched.NoiseStreams` does.
* ``roofline``: the bare inverted-L product ``x @ Ad.T + u @ Bd.T`` (12 states, 2 inputs) at
  the same N, the denominator of the "% roofline" columns of docs/performance.md.

Prints ns per normal and each scheme's time as % of the roofline product, medians of
interleaved rounds in one process (the machine is noisy: only same-run ratios mean much).

Usage: ``python benchmarks/noise_generators.py [--copies 1024] [--width 3] [--check]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

try:
    import numba
except ImportError as exc:  # the benchmark is about a compiled kernel
    raise SystemExit("benchmarks/noise_generators.py needs numba (pip install -e .[fast])") from exc

# Philox4x64-10 constants (Salmon et al. 2011, Random123's philox.h)
_M0 = np.uint64(0xD2E7470EE14C6C93)
_M1 = np.uint64(0xCA5A826395121157)
_W0 = np.uint64(0x9E3779B97F4A7C15)
_W1 = np.uint64(0xBB67AE8584CAA73B)
_LO32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0  # 2**-53


@numba.njit(inline="always")
def _mulhilo(a, b):
    """High and low 64-bit words of the 128-bit product ``a * b`` (uint64 operands)."""
    a_lo, a_hi = a & _LO32, a >> _S32
    b_lo, b_hi = b & _LO32, b >> _S32
    ll, lh, hl, hh = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    mid = (ll >> _S32) + (lh & _LO32) + (hl & _LO32)
    return hh + (lh >> _S32) + (hl >> _S32) + (mid >> _S32), a * b


@numba.njit(inline="always")
def _philox4x64_10(c0, c1, c2, c3, k0, k1):
    """The Philox4x64 bijection with 10 rounds: counter (c0..c3), key (k0, k1) -> 4 words."""
    for r in range(10):
        if r:
            k0 += _W0
            k1 += _W1
        hi0, lo0 = _mulhilo(_M0, c0)
        hi1, lo1 = _mulhilo(_M1, c2)
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    return c0, c1, c2, c3


@numba.njit(cache=True)
def philox_raw(keys, step, out):
    """Four raw 64-bit words per copy: Philox4x64-10 of counter ``(step, 0, 0, 0)`` under
    copy ``c``'s key ``keys[c]`` (uint64 ``(n, 2)``), into ``out`` (uint64 ``(n, 4)``)."""
    s = np.uint64(step)
    z = np.uint64(0)
    for c in range(keys.shape[0]):
        w = _philox4x64_10(s, z, z, z, keys[c, 0], keys[c, 1])
        for j in range(4):
            out[c, j] = w[j]


@numba.njit(cache=True)
def philox_normals(keys, step, out):
    """Standard normals ``out`` (float64 ``(n, width)``, width <= 4) of copy ``c`` at step
    ``step``: Box-Muller on 53-bit uniforms from Philox4x64-10 of counter ``(step, 0, 0, 0)``
    under ``keys[c]``. Normals ``2j, 2j + 1`` use words ``2j, 2j + 1``."""
    s = np.uint64(step)
    z = np.uint64(0)
    width = out.shape[1]
    for c in range(keys.shape[0]):
        w = _philox4x64_10(s, z, z, z, keys[c, 0], keys[c, 1])
        for j in range(0, width, 2):
            u1 = ((w[j] >> _S11) + np.uint64(1)) * _TWO_M53  # (0, 1]: log is finite
            u2 = (w[j + 1] >> _S11) * _TWO_M53
            rad = np.sqrt(-2.0 * np.log(u1))
            out[c, j] = rad * np.cos(2.0 * np.pi * u2)
            if j + 1 < width:
                out[c, j + 1] = rad * np.sin(2.0 * np.pi * u2)


def check_against_numpy(n_keys: int = 8, n_steps: int = 64) -> None:
    """Raw words of :func:`philox_raw` equal numpy's Philox stream bit for bit.

    numpy's ``Philox(key=k)`` starts at counter 0 and increments the counter *before*
    producing each block of 4 words, so its words ``4t .. 4t + 3`` are the bijection of
    counter ``t + 1``."""
    rng = np.random.default_rng(2026)
    keys = rng.integers(0, 2**63, (n_keys, 2), dtype=np.uint64)
    out = np.empty((n_keys, 4), dtype=np.uint64)
    for c in range(n_keys):
        ref = np.random.Philox(key=keys[c]).random_raw(4 * n_steps).reshape(n_steps, 4)
        for t in range(n_steps):
            philox_raw(keys, t + 1, out)
            if not np.array_equal(out[c], ref[t]):
                raise AssertionError(f"copy {c} step {t}: {out[c]} != numpy {ref[t]}")
    normals = np.empty((200_000, 2))
    philox_normals(rng.integers(0, 2**63, (200_000, 2), dtype=np.uint64), 1, normals)
    m, v = normals.mean(), normals.var()
    if abs(m) > 0.01 or abs(v - 1.0) > 0.01:  # 4e5 normals: std errors 0.0016 / 0.0022
        raise AssertionError(f"Box-Muller normals: mean {m}, variance {v}")
    print(
        f"check: Philox4x64-10 words equal numpy.random.Philox for {n_keys} keys x "
        f"{n_steps} counters; 4e5 normals mean {m:+.4f}, variance {v:.4f}"
    )


def _rounds(fns: dict, repeats: int, steps: int) -> dict:
    """Median seconds per step of each callable ``fn(t)``, rounds interleaved."""
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            for t in range(steps):
                fn(t)
            times[k].append((time.perf_counter() - t0) / steps)
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--copies", type=int, default=1024)
    p.add_argument("--width", type=int, default=3, help="normals per copy and step (<= 4)")
    p.add_argument("--steps", type=int, default=1024)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--check", action="store_true", help="only the bit-for-bit check")
    args = p.parse_args(argv)
    check_against_numpy()
    if args.check:
        return 0
    n, w, block = args.copies, args.width, 256
    keys = np.random.default_rng(0).integers(0, 2**63, (n, 2), dtype=np.uint64)
    normals = np.empty((n, w))
    words = np.empty((n, 4), dtype=np.uint64)
    rngs = [np.random.default_rng(i) for i in range(n)]
    buf = np.empty((n, block, w))

    def pcg64_blocks(t):
        if t % block == 0:
            for i, g in enumerate(rngs):
                g.standard_normal((block, w), out=buf[i])
        return buf[:, t % block]

    rng = np.random.default_rng(1)
    x, u = rng.standard_normal((n, 12)), rng.standard_normal((n, 2))
    Ad, Bd = rng.standard_normal((12, 12)) * 0.1, rng.standard_normal((12, 2))
    xo = np.empty_like(x)

    def roofline(t):
        np.add(np.matmul(x, Ad.T, out=xo), u @ Bd.T, out=xo)

    res = _rounds(
        {
            "roofline": roofline,
            "pcg64_blocks": pcg64_blocks,
            "philox_raw": lambda t: philox_raw(keys, t, words),
            "philox_normals": lambda t: philox_normals(keys, t, normals),
        },
        args.repeats,
        args.steps,
    )
    print(
        f"{n} copies x {w} normals per step, medians of {args.repeats} interleaved rounds "
        f"of {args.steps} steps"
    )
    print("| scheme | us per step | ns per normal | % of roofline product |")
    print("|---|---|---|---|")
    for k, s in res.items():
        per = "–" if k == "roofline" else f"{s / (n * w) * 1e9:.2f}"
        print(f"| {k} | {s * 1e6:.1f} | {per} | {100 * s / res['roofline']:.0f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
