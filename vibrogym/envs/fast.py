"""Optional compiled kernels for the single-env hot paths (numba, the ``fast`` extra).

Numpy costs about half a microsecond per call on the tiny arrays of a single env, so a step
of a few such calls is bounded by call overhead, not arithmetic. With numba installed
(``pip install vibrogym[fast]``) the cores run their single-copy step as one compiled call:

* :func:`linear_step_one`: the stacked product of :mod:`vibrogym.envs.stacked` on quiet
  steps (no scheduled event, no random force; the numpy path handles the others);
* the AMB spindle's control period, in its own module :mod:`vibrogym.envs.amb_kernel`
  (one kernel over all copies of a vector env);
* :func:`gather_noise`: one step of the per-copy noise blocks of copies that read their
  blocks at different positions (:class:`vibrogym.envs.batched.NoiseStreams` after partial
  resets); a copy of numbers, so both paths give the same arrays bit for bit.

Without numba (or with the environment variable ``VIBROGYM_NUMBA=0``) :data:`HAVE_NUMBA` is
False and the numpy code paths run instead. Both give the same trajectories to rounding: the
kernels add the same terms in a different order (checked in ``tests/test_fast_kernels.py``
over whole episodes, the AMB included: observations (float32) to 1e-6 relative, rewards to
1e-9 relative). Why hand-written:
no library offers a fused "matrix product + noise + reward" step, and these loops are the
plain definitions of the numpy expressions they replace.
"""

from __future__ import annotations

import os


try:
    if os.environ.get("VIBROGYM_NUMBA", "1") == "0":
        raise ImportError("disabled by VIBROGYM_NUMBA=0")
    import numba
except ImportError:  # the numpy paths run instead
    numba = None  # type: ignore[assignment]  # optional import (no Optional module type)

#: True when the compiled kernels are available (numba installed and not disabled).
HAVE_NUMBA = numba is not None


def _njit(fn):
    if numba is None:
        return None
    return numba.njit(cache=True, nogil=True)(fn)


def _linear_step_one(a, noise, scale, src, dst, MT, win, wts):
    """One quiet step of copy 0 of a :class:`~vibrogym.envs.stacked.StackedLinearCore`.

    ``a`` (m,) normalised action; ``noise`` (w,) standard normals (w <= p + 1);
    ``scale`` (p + 1,) their standard deviations; ``src``/``dst`` the (width, 1) work
    buffers; ``MT`` the transposed stacked matrix; ``win`` copy 0's (window, p) float32
    observation window; ``wts`` (q + m,) reward weights. Returns the reward.
    """
    m = a.shape[0]
    rows, cut = MT.shape
    for j in range(m):
        src[j, 0] = a[j]
    for r in range(rows):
        acc = 0.0
        for c in range(cut):
            acc += MT[r, c] * src[c, 0]
        dst[m + 1 + r, 0] = acc
    nwin, p = win.shape
    for k in range(nwin - 1):
        for j in range(p):
            win[k, j] = win[k + 1, j]
    w = noise.shape[0]
    for j in range(p):
        e = noise[j] * scale[j] if j < w else 0.0
        win[nwin - 1, j] = dst[cut + j, 0] + e
    reward = 0.0
    for j in range(wts.shape[0]):
        v = dst[cut + j, 0]
        reward += wts[j] * (v * v)
    return reward


linear_step_one = _njit(_linear_step_one)


def _gather_noise_py(cbuf, pos, frozen, out):
    """``out[i] = cbuf[i, pos[i]]`` and ``pos[i] += 1`` for every copy ``i`` not ``frozen``;
    a frozen copy gets a zero row and keeps its position. Returns whether every position is
    equal afterwards (the copies lined up again)."""
    n, _, w = cbuf.shape
    for i in range(n):
        if frozen[i]:
            for j in range(w):
                out[i, j] = 0.0
        else:
            p = pos[i]
            for j in range(w):
                out[i, j] = cbuf[i, p, j]
            pos[i] = p + 1
    for i in range(1, n):
        if pos[i] != pos[0]:
            return False
    return True


#: :func:`_gather_noise_py` compiled (None without numba: the numpy path runs).
gather_noise = _njit(_gather_noise_py)
