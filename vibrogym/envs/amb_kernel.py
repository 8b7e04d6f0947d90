"""Compiled fast path of the AMB spindle's control period (numba, the ``fast`` extra).

The definition of the step is :mod:`vibrogym.plants.amb.dynamics` (array-API, numpy and
torch); this module is the same arithmetic fused into one numba kernel over all copies of a
vector env (or the one copy of the single env), held equal to the definition by
``tests/test_fast_kernels.py``. It replaces, per control period, about 15 numpy calls per
sub-step by one call.

How it is fast, and why its results do not depend on the batch size:

* **Feature-major chunks.** Copies are processed in chunks of :data:`CHUNK`: a chunk's packed
  rows (:func:`amb_layout`) are transposed into a ``(columns, chunk)`` work array, so every
  operation below runs over a contiguous row of copies and LLVM vectorises it (SIMD over
  copies); the rows are written back at the end.
* **Sparse propagators.** The sub-step matrices (magnet coordinates ``P``, propagator ``Mz``,
  held-input map ``Gu``) are mostly exact zeros (decoupled planes at standstill, structural
  zeros of the maps); :func:`amb_matrices` keeps each output's non-zero terms *in their row
  order*, so every sum adds the same non-zero products in the same order as the dense
  row-by-row sum it replaces (adding an exact ``0 * z`` term changes nothing for finite
  ``z``). Each copy's arithmetic is therefore the same sequence of IEEE operations whatever
  the chunk, the batch size or the vector width (numba compiles without fast-math, so no
  reassociation or fused multiply-add): a copy's step does not depend on the chunk or the
  batch size, bit for bit (measured 2026-12-21: 15 identical copies, every lane equal to
  :data:`amb_step_one`). The env's reset is not covered: its start gaps and PD states come
  from numpy products of the reset rows, whose last bits depend on how many rows are reset
  together, so copy ``i`` of a vector env matches the single env seeded ``seed + i`` to
  rounding (about 1e-16 of the state), not bit for bit (docs/performance.md).
* No Python-level work per copy; the division is compiled without zero checks
  (``error_model="numpy"``: a frozen copy's values are computed and discarded). With one
  copy (the single env) the sparse sums run as scalar loops: setting up a vector loop per
  term would cost more than the term.
"""

from __future__ import annotations

import types

import numpy as np

from vibrogym.envs.fast import HAVE_NUMBA, numba

#: Copies per feature-major chunk (work arrays of ~60 x CHUNK doubles stay in L1/L2).
CHUNK = 64

#: Per-copy row of the AMB kernel: the simulator's part (state ``s`` (16), previous magnet
#: residual (4), unbalance angle (rad), speed (rad/s), unbalance force amplitude
#: ``U Omega^2`` (N), touchdown flag) then the env's part (PD states (4 x o), last
#: measured gaps (4, m), held external force (4, N), command about the weight current
#: (4, A), noise-free gaps (4, m), amplifier saturation flags (4, 0/1), sensor noise std
#: (m)). See :func:`amb_layout`.
AMB_SIM_FIELDS = (("s", 16), ("r_prev", 4), ("theta", 1), ("omega", 1), ("unb_amp", 1),
                  ("touchdown", 1))


def amb_layout(pd_states: int) -> dict[str, slice]:
    """Column slices of the packed per-copy row of :func:`amb_step` (``pd_states`` = o)."""
    fields = AMB_SIM_FIELDS + (("pd", 4 * pd_states), ("y_meas", 4), ("force", 4),
                               ("command", 4), ("y_true", 4), ("saturated", 4), ("std", 1))
    out, c = {}, 0
    for name, width in fields:
        out[name] = slice(c, c + width)
        c += width
    return out


def _sparse_columns(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ptr, row, val)``: the non-zero entries of each column of ``M``, rows ascending."""
    ptr, rows, vals = [0], [], []
    for col in range(M.shape[1]):
        nz = np.flatnonzero(M[:, col])
        rows.extend(nz.tolist())
        vals.extend(M[nz, col].tolist())
        ptr.append(len(rows))
    return np.array(ptr, dtype=np.int64), np.array(rows, dtype=np.int64), np.array(vals)


def amb_matrices(P, Mz, Gu, g, TbT, TsT, pdm) -> tuple[np.ndarray, np.ndarray]:
    """The constant matrices of :func:`amb_step` as ``(floats, ints)``.

    ``P`` (16, 20) state -> magnet coordinates, ``Mz`` (26, 16) sub-step propagator rows,
    ``Gu`` (4, 16) held-command map, ``g`` (16,) held weight, ``TbT`` / ``TsT`` (6, 4)
    bearing / sensor maps, ``pdm`` (o + 3, o) the PD's ``[A'; B'; C; [D, 0...]]``.
    ``ints`` starts with 6 offsets into itself (the column pointers and rows of ``P``,
    ``Mz``, ``Gu``), ``floats`` with 7 offsets (as floats) of the values, ``g``, ``TbT``,
    ``TsT`` and ``pdm`` blocks.
    """
    blocks = [_sparse_columns(np.asarray(M, dtype=float)) for M in (P, Mz, Gu)]
    ints, fl = [], []
    i_off = 6
    f_off = 7
    i_head, f_head = [], []
    for ptr, row, val in blocks:
        i_head += [i_off + len(ints), i_off + len(ints) + ptr.size]
        ints += ptr.tolist() + row.tolist()
        f_head.append(f_off + len(fl))
        fl += val.tolist()
    for dense in (g, TbT, TsT, pdm):
        f_head.append(f_off + len(fl))
        fl += np.asarray(dense, dtype=float).ravel().tolist()
    return (np.array(f_head + fl, dtype=float), np.array(i_head + ints, dtype=np.int64))


def _sparse_product_py(out, src, mi, mf, ptr, row, val, ncols, m):
    """``out[col, :m] = sum_e src[row_e, :m] * val_e`` for ``col < ncols``: one column of a
    sparse matrix (:func:`_sparse_columns`' layout in ``mi`` / ``mf`` at the offsets ``ptr``,
    ``row``, ``val``) per output row, its non-zero terms summed in row order. One copy
    (``m == 1``, the single env) takes a scalar sum: no vector-loop set-up per term."""
    for col in range(ncols):
        if m == 1:
            s1 = 0.0
            for e in range(mi[ptr + col], mi[ptr + col + 1]):
                s1 += src[mi[row + e], 0] * mf[val + e]
            out[col, 0] = s1
            continue
        for b in range(m):
            out[col, b] = 0.0
        for e in range(mi[ptr + col], mi[ptr + col + 1]):
            rr = mi[row + e]
            v = mf[val + e]
            for b in range(m):
                out[col, b] += src[rr, b] * v


#: :func:`_sparse_product_py` compiled and inlined into the kernel (numba), the name the
#: kernel calls.
_sparse_product = (numba.njit(inline="always", cache=True, nogil=True)(_sparse_product_py)
                   if HAVE_NUMBA else _sparse_product_py)


def _bearing_product_py(out, src, mf, off, m):
    """``out[a, :m] = sum_r src[r, :m] * mf[off + 4 r + a]`` for the 4 bearing axes
    ``a`` and the 6 rigid-body coordinates ``r`` (a dense 6 x 4 map stored row-major at
    ``off``: the bearing displacements or the sensor gaps), summed in ``r`` order."""
    for a in range(4):
        for b in range(m):
            out[a, b] = 0.0
        for r in range(6):
            v = mf[off + r * 4 + a]
            for b in range(m):
                out[a, b] += src[r, b] * v


#: :func:`_bearing_product_py` compiled and inlined into the kernel (numba).
_bearing_product = (numba.njit(inline="always", cache=True, nogil=True)(_bearing_product_py)
                    if HAVE_NUMBA else _bearing_product_py)


def _amb_step(action, noise, st, c, mf, mi, obs_last, reward):
    """One control period of every copy of the AMB env (one packed row of ``st`` per copy).

    ``st``: rows of :func:`amb_layout`; ``mf``, ``mi``: :func:`amb_matrices` of the sub-step
    propagator of :class:`~vibrogym.plants.amb.simulate.AMBSimulator` (one speed for all
    copies), the bearing/sensor maps and the PD; ``c`` the constants of
    :meth:`vibrogym.envs.amb.AMBSpindleCore._kernel_constants`. Writes the newest
    measurement into ``obs_last`` (n, 4) and the rewards into ``reward`` (n,); returns the
    reward of the last copy (the single env's reward). The arithmetic is that of
    :func:`vibrogym.plants.amb.dynamics.env_step` (see the module docstring).
    """
    n, width = st.shape
    nw = noise.shape[1]
    num0, g0, limit, clear2 = c[0], c[1], c[2], c[3]
    dt, penalty, rscale, force_noise = c[4], c[5], c[6], c[7]
    substeps, has_pd, has_unb, o = int(c[8]), c[9] != 0.0, c[10] != 0.0, int(c[11])
    p_ptr, p_row, m_ptr, m_row, u_ptr, u_row = mi[0], mi[1], mi[2], mi[3], mi[4], mi[5]
    p_val, m_val, u_val = int(mf[0]), int(mf[1]), int(mf[2])
    g_off, tb_off, ts_off, pd_off = int(mf[3]), int(mf[4]), int(mf[5]), int(mf[6])
    ns = 16
    o_r, o_th, o_om, o_ua, o_td = 16, 20, 21, 22, 23
    o_pd = 24
    o_y = o_pd + 4 * o
    o_f, o_cmd, o_yt, o_sat, o_std = o_y + 4, o_y + 8, o_y + 12, o_y + 16, o_y + 20
    B = CHUNK if n > CHUNK else n
    buf = np.empty((width, B))
    z = np.empty((26, B))
    t = np.empty((20, B))
    held = np.empty((ns, B))
    cmd = np.empty((4, B))
    fext = np.empty((4, B))
    rp = np.empty((4, B))
    acc = np.empty(B)
    pdn = np.empty((o, B))
    frozen = np.empty(B, dtype=np.bool_)
    y4 = np.empty((4, B))
    for i0 in range(0, n, B):
        m = 1 if CHUNK == 1 else min(B, n - i0)  # (a compile-time 1 in amb_step_one)
        for b in range(m):
            for col in range(width):
                buf[col, b] = st[i0 + b, col]
        # command: action (+ the internal PD on the last measurement), about the weight current
        for a in range(4):
            sc = c[16 + a]
            for b in range(m):
                cmd[a, b] = action[i0 + b, a] * sc  # u (the total command comes below)
            if has_pd:
                xo = o_pd + a * o
                for b in range(m):
                    acc[b] = 0.0
                for k in range(o):
                    ck = mf[pd_off + (o + 1) * o + k]
                    for b in range(m):
                        acc[b] += buf[xo + k, b] * ck
                dd = mf[pd_off + (o + 2) * o]
                for b in range(m):
                    acc[b] += dd * buf[o_y + a, b]
                for k in range(o):
                    for b in range(m):
                        pdn[k, b] = 0.0
                    for l in range(o):
                        alk = mf[pd_off + l * o + k]
                        for b in range(m):
                            pdn[k, b] += buf[xo + l, b] * alk
                    bk = mf[pd_off + o * o + k]
                    for b in range(m):
                        pdn[k, b] = pdn[k, b] + buf[o_y + a, b] * bk
                for k in range(o):
                    for b in range(m):
                        buf[xo + k, b] = pdn[k, b]
                for b in range(m):
                    cmd[a, b] += acc[b]
            ieq = c[12 + a]
            for b in range(m):
                u = cmd[a, b]
                buf[o_cmd + a, b] = u
                v = u + ieq
                cmd[a, b] = -limit if v < -limit else (limit if v > limit else v)
                buf[o_sat + a, b] = 1.0 if abs(v) > limit else 0.0
                fext[a, b] = buf[o_f + a, b]
            if nw > 4 + a:
                for b in range(m):
                    fext[a, b] += force_noise * noise[i0 + b, 4 + a]
        # held inputs: Gu' cmd + g (non-zero terms in row order)
        _sparse_product(held, cmd, mi, mf, u_ptr, u_row, u_val, ns, m)
        for r in range(ns):
            gr = mf[g_off + r]
            for b in range(m):
                held[r, b] += gr
        for r in range(ns):
            for b in range(m):
                z[r, b] = buf[r, b]
        for a in range(4):
            for b in range(m):
                rp[a, b] = buf[o_r + a, b]
        for j in range(substeps):
            _sparse_product(t, z, mi, mf, p_ptr, p_row, p_val, 20, m)  # magnet coords P' s
            for a in range(4):  # exact pair force minus its linearisation
                for b in range(m):
                    qp = (num0 + t[a, b]) / (g0 - t[8 + a, b])
                    qm = (num0 + t[4 + a, b]) / (g0 - t[12 + a, b])
                    res = (qp * qp - qm * qm) - t[16 + a, b]
                    z[22 + a, b] = res - rp[a, b]
                    z[16 + a, b] = res + fext[a, b]
                    rp[a, b] = res
            if has_unb:
                mid = c[28 + j]
                for b in range(m):
                    ang = buf[o_th, b] + buf[o_om, b] * mid
                    z[20, b] = buf[o_ua, b] * np.cos(ang)
                    z[21, b] = buf[o_ua, b] * np.sin(ang)
            else:
                for b in range(m):
                    z[20, b] = 0.0
                    z[21, b] = 0.0
            _sparse_product(t, z, mi, mf, m_ptr, m_row, m_val, ns, m)  # s_next = Mz' z + held
            for col in range(ns):
                for b in range(m):
                    z[col, b] = t[col, b] + held[col, b]
        # touchdown (copies already down keep their state and residual: frozen)
        _bearing_product(t, z, mf, tb_off, m)  # bearing displacements of the new state
        for b in range(m):
            frozen[b] = buf[o_td, b] != 0.0
        for r in range(ns):
            for b in range(m):
                buf[r, b] = buf[r, b] if frozen[b] else z[r, b]
        for a in range(4):
            for b in range(m):
                buf[o_r + a, b] = buf[o_r + a, b] if frozen[b] else rp[a, b]
        for b in range(m):
            left = 0.0
            left += t[0, b] * t[0, b]
            left += t[2, b] * t[2, b]
            right = 0.0
            right += t[1, b] * t[1, b]
            right += t[3, b] * t[3, b]
            if not frozen[b] and max(left, right) >= clear2:
                buf[o_td, b] = 1.0
        for b in range(m):
            buf[o_th, b] += buf[o_om, b] * dt
        # measurement and reward
        _bearing_product(y4, buf, mf, ts_off, m)  # sensor gaps of the new state
        for b in range(m):
            acc[b] = 0.0
        for a in range(4):
            qa, ra = c[20 + a], c[24 + a]
            for b in range(m):
                buf[o_yt + a, b] = y4[a, b]
                buf[o_y + a, b] = y4[a, b]
            if nw > a:
                for b in range(m):
                    buf[o_y + a, b] += buf[o_std, b] * noise[i0 + b, a]
            for b in range(m):
                obs_last[i0 + b, a] = buf[o_y + a, b]
                acc[b] += qa * (y4[a, b] * y4[a, b]) + ra * (buf[o_cmd + a, b] * buf[o_cmd + a, b])
        for b in range(m):
            rew = -rscale * acc[b]
            if buf[o_td, b] != 0.0 and not frozen[b]:
                rew -= penalty
            reward[i0 + b] = rew
        for b in range(m):
            for col in range(width):
                st[i0 + b, col] = buf[col, b]
    return reward[n - 1]


def _compile(chunk: int, name: str):
    """``_amb_step`` compiled with the chunk size ``chunk`` as a compile-time constant (its
    own module globals): with ``chunk = 1`` every loop over the chunk has one iteration
    known to the compiler, which removes them (the single env's kernel)."""
    if not HAVE_NUMBA:
        return None
    fn = types.FunctionType(_amb_step.__code__, {**_amb_step.__globals__, "CHUNK": chunk},
                            name)
    fn.__qualname__ = name
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


#: The kernel over any number of copies (chunks of :data:`CHUNK`).
amb_step = _compile(CHUNK, "amb_step")
#: The same kernel for exactly one copy (the single env; same arithmetic, no chunk loops).
amb_step_one = _compile(1, "amb_step_one")
