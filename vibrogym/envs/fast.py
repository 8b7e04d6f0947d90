"""Optional compiled kernels for the single-env hot paths (numba, the ``fast`` extra).

Numpy costs about half a microsecond per call on the tiny arrays of a single env, so a step
of a few such calls is bounded by call overhead, not arithmetic. With numba installed
(``pip install vibrogym[fast]``) the cores run their single-copy step as one compiled call:

* :func:`linear_step_one`: the stacked product of :mod:`vibrogym.envs.stacked` on quiet
  steps (no scheduled event, no random force; the numpy path handles the others);
* :func:`amb_step` (in :mod:`vibrogym.plants.amb.simulate`'s terms): internal PD,
  the exponential-Euler sub-steps with the exact magnet forces, touchdown, measurement and
  reward of :mod:`vibrogym.envs.amb`, for any number of copies (the vector env uses it up to
  :data:`AMB_KERNEL_MAX_COPIES` copies, beyond which batched BLAS products are faster).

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

import numpy as np

try:
    if os.environ.get("VIBROGYM_NUMBA", "1") == "0":
        raise ImportError("disabled by VIBROGYM_NUMBA=0")
    import numba
except ImportError:  # the numpy paths run instead
    numba = None

#: True when the compiled kernels are available (numba installed and not disabled).
HAVE_NUMBA = numba is not None

#: Largest vector env that steps the AMB through the compiled per-copy kernel.
AMB_KERNEL_MAX_COPIES = 64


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


# -- the AMB spindle ---------------------------------------------------------------------
#: Per-copy row of the AMB kernel: the simulator's part (state ``s`` (16), previous magnet
#: residual (4), unbalance angle (rad), speed (rad/s), unbalance force amplitude
#: ``U Omega^2`` (N), touchdown flag) then the env's part (PD states (4 x o), last
#: measured gaps (4, m), held external force (4, N), command about the weight current
#: (4, A), noise-free gaps (4, m), amplifier saturation flags (4, 0/1), sensor noise std
#: (m)). See :func:`amb_layout`.
AMB_SIM_FIELDS = (("s", 16), ("r_prev", 4), ("theta", 1), ("omega", 1), ("unb_amp", 1),
                  ("touchdown", 1))
AMB_SIM_WIDTH = 24


def amb_layout(pd_states: int) -> dict[str, slice]:
    """Column slices of the packed per-copy row of :func:`amb_step` (``pd_states`` = o)."""
    fields = AMB_SIM_FIELDS + (("pd", 4 * pd_states), ("y_meas", 4), ("force", 4),
                               ("command", 4), ("y_true", 4), ("saturated", 4), ("std", 1))
    out, c = {}, 0
    for name, width in fields:
        out[name] = slice(c, c + width)
        c += width
    return out


def amb_matrices(P, Mz, Gu, g, TbT, TsT, pdm) -> np.ndarray:
    """The constant matrices of :func:`amb_step` stacked into one ``(59 + o + 3, 20)`` array:
    rows ``P`` (16, 20) | ``Mz`` (26, 16) | ``Gu`` (4, 16) | ``g`` (1, 16) | ``TbT`` (6, 4) |
    ``TsT`` (6, 4) | PD ``[A'; B'; C; [D, 0...]]`` (o + 3, o)."""
    o = pdm.shape[1]
    out = np.zeros((59 + o + 3, 20))
    out[0:16] = P
    out[16:42, :16] = Mz
    out[42:46, :16] = Gu
    out[46, :16] = g
    out[47:53, :4] = TbT
    out[53:59, :4] = TsT
    out[59:, :o] = pdm
    return out


def _vecmat_py(z, M, rows, cols, out):
    """``out[:cols] = z[:rows] @ M[:rows, :cols]``, summed over the rows in order."""
    for col in range(cols):
        out[col] = 0.0
    for r in range(rows):
        zr = z[r]
        for col in range(cols):
            out[col] += zr * M[r, col]


_vecmat = _njit(_vecmat_py) or _vecmat_py


def _amb_step(action, noise, st, mats, c, obs_last, reward):
    """One control period of every copy of the AMB env (one packed row of ``st`` per copy).

    ``st``: rows of :func:`amb_layout`; ``mats``: :func:`amb_matrices` of the sub-step
    propagator of :class:`~vibrogym.plants.amb.simulate.AMBSimulator` (one speed for all
    copies), the bearing/sensor maps and the PD; ``c`` the constants of
    :meth:`vibrogym.envs.amb.AMBSpindleCore._kernel_constants`. Writes the newest
    measurement into ``obs_last`` (n, 4) and the rewards into ``reward`` (n,); returns the
    reward of the last copy (the single env's reward).
    """
    n = st.shape[0]
    nw = noise.shape[1]
    num0, g0, limit, clear2 = c[0], c[1], c[2], c[3]
    dt, penalty, rscale, force_noise = c[4], c[5], c[6], c[7]
    substeps, has_pd, has_unb, o = int(c[8]), c[9] != 0.0, c[10] != 0.0, int(c[11])
    P, Mz, Gu, g = mats[0:16], mats[16:42, :16], mats[42:46, :16], mats[46, :16]
    TbT, TsT, pdm = mats[47:53, :4], mats[53:59, :4], mats[59:, :o]
    ns = 16
    o_r, o_th, o_om, o_ua, o_td = 16, 20, 21, 22, 23
    o_pd = 24
    o_y = o_pd + 4 * o
    o_f, o_cmd, o_yt, o_sat, o_std = o_y + 4, o_y + 8, o_y + 12, o_y + 16, o_y + 20
    z = np.empty(26)
    t = np.empty(20)
    held = np.empty(ns)
    cmd = np.empty(4)
    fext = np.empty(4)
    for i in range(n):
        # command: action (+ the internal PD on the last measurement), about the weight current
        for a in range(4):
            u = action[i, a] * c[16 + a]
            if has_pd:
                y = st[i, o_y + a]
                acc = 0.0
                for k in range(o):
                    acc += st[i, o_pd + a * o + k] * pdm[o + 1, k]
                acc += pdm[o + 2, 0] * y
                for k in range(o):
                    nxt = 0.0
                    for l in range(o):
                        nxt += st[i, o_pd + a * o + l] * pdm[l, k]
                    t[k] = nxt + y * pdm[o, k]
                for k in range(o):
                    st[i, o_pd + a * o + k] = t[k]
                u += acc
            st[i, o_cmd + a] = u
            v = u + c[12 + a]
            cmd[a] = -limit if v < -limit else (limit if v > limit else v)
            st[i, o_sat + a] = 1.0 if abs(v) > limit else 0.0
            fext[a] = st[i, o_f + a]
            if nw > 4 + a:
                fext[a] += force_noise * noise[i, 4 + a]
        frozen = st[i, o_td] != 0.0
        if not frozen:
            for r in range(ns):
                held[r] = 0.0
            for a in range(4):
                ca = cmd[a]
                for r in range(ns):
                    held[r] += ca * Gu[a, r]
            for r in range(ns):
                held[r] += g[r]
            for r in range(ns):
                z[r] = st[i, r]
            for j in range(substeps):
                _vecmat(z, P, ns, 20, t)
                for a in range(4):
                    qp = (num0 + t[a]) / (g0 - t[8 + a])
                    qm = (num0 + t[4 + a]) / (g0 - t[12 + a])
                    res = (qp * qp - qm * qm) - t[16 + a]
                    z[22 + a] = res - st[i, o_r + a]
                    z[16 + a] = res + fext[a]
                    st[i, o_r + a] = res
                if has_unb:
                    ang = st[i, o_th] + st[i, o_om] * c[28 + j]
                    z[20] = st[i, o_ua] * np.cos(ang)
                    z[21] = st[i, o_ua] * np.sin(ang)
                else:
                    z[20] = 0.0
                    z[21] = 0.0
                _vecmat(z, Mz, 26, ns, t)
                for col in range(ns):
                    z[col] = t[col] + held[col]
            for r in range(ns):
                st[i, r] = z[r]
            left = 0.0
            right = 0.0
            for a in range(4):
                acc = 0.0
                for r in range(6):
                    acc += z[r] * TbT[r, a]
                if a % 2 == 0:
                    left += acc * acc
                else:
                    right += acc * acc
            if max(left, right) >= clear2:
                st[i, o_td] = 1.0
        st[i, o_th] += st[i, o_om] * dt
        cost = 0.0
        for a in range(4):
            acc = 0.0
            for r in range(6):
                acc += st[i, r] * TsT[r, a]
            st[i, o_yt + a] = acc
            ym = acc
            if nw > a:
                ym += st[i, o_std] * noise[i, a]
            st[i, o_y + a] = ym
            obs_last[i, a] = ym
            u = st[i, o_cmd + a]
            cost += c[20 + a] * (acc * acc) + c[24 + a] * (u * u)
        reward[i] = -rscale * cost
        if st[i, o_td] != 0.0 and not frozen:
            reward[i] -= penalty
    return reward[n - 1]


amb_step = _njit(_amb_step)
