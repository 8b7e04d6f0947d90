"""Compiled fast path of the AMB spindle's control period (numba, the ``fast`` extra).

The definition of the step is :mod:`vibrogym.plants.amb.dynamics` (array-API, numpy and
torch); this module is the same arithmetic fused into one numba kernel over all copies of a
vector env (or the one copy of the single env), held equal to the definition by
``tests/test_fast_kernels.py``. It replaces, per control period, about 15 numpy calls per
sub-step by one call.

What it shares with the definition, and what it restates:

* **Shared**: every index. The packed per-copy row, the constants vector, the sub-step
  input ``z``, the magnet coordinates ``t = P' s`` and the noise columns are the named
  blocks of :mod:`vibrogym.plants.amb.layout`, which numba reads as compile-time constants
  (module-level named tuples); the headers of :func:`amb_matrices`' arrays are
  :data:`MATRIX_INTS` / :data:`MATRIX_FLOATS`. The exact magnet law is one function,
  :func:`~vibrogym.plants.amb.dynamics.pair_residual`, compiled here for scalars.
* **Restated**: the order of the control period (command, PD, saturation, held inputs,
  sub-steps, freezing, touchdown test, measurement, reward). numba cannot run the
  definition itself: it is written against ``array_api_compat`` namespaces (numba compiles
  neither those nor torch), and its products are BLAS calls on whole arrays, whose
  summation order (blocked, vectorised over the inner dimension) the kernel's sparse
  per-copy sums do not reproduce. Calling shared elementwise helpers for the PD and the
  reward would not remove the restatement either: their sums would have to take one
  order in both paths, which changes the seeded trajectories of one of them, and the
  numpy path's temporaries per sub-step are what the kernel exists to avoid. The kernel
  therefore agrees with the definition to rounding, not bit for bit, and the test holds
  it there.

How it is fast, and why its results do not depend on the batch size:

* **Feature-major chunks.** Copies are processed in chunks of :data:`CHUNK`: a chunk's packed
  rows (:class:`~vibrogym.plants.amb.layout.RowLayout`) are transposed into a
  ``(columns, chunk)`` work array, so every operation below runs over a contiguous row of
  copies and LLVM vectorises it (SIMD over copies); the rows are written back at the end.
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

import hashlib
import types
from typing import NamedTuple

import numpy as np

from vibrogym.envs.fast import HAVE_NUMBA, numba
from vibrogym.plants.amb.dynamics import pair_residual
from vibrogym.plants.amb.layout import (
    AXIS,
    CONSTANTS,
    MAGNET,
    N_AXES,
    NOISE,
    ROW,
    STATE,
    SUBSTEP,
    Block,
    lay_out,
    packed_layout,
)
from vibrogym.plants.amb.rotor import N_POS

#: Copies per feature-major chunk (work arrays of ~60 x CHUNK doubles stay in L1/L2).
CHUNK = 64


@packed_layout
class MatrixInts(NamedTuple):
    """Header of :func:`amb_matrices`' int array: where each sparse matrix's column pointers
    and rows start in it (:func:`_sparse_columns`' layout)."""

    p_ptr: Block  # P (16, 20): state -> magnet coordinates
    p_row: Block
    mz_ptr: Block  # Mz (26, 16): sub-step propagator rows
    mz_row: Block
    gu_ptr: Block  # Gu (4, 16): held-command map
    gu_row: Block


@packed_layout
class MatrixFloats(NamedTuple):
    """Header of :func:`amb_matrices`' float array: where each block starts in it."""

    p_val: Block  # the non-zero values of P, Mz and Gu (column by column)
    mz_val: Block
    gu_val: Block
    g: Block  # (16,) held weight input of a sub-step
    tbt: Block  # (6, 4) position -> bearing displacements, row-major
    tst: Block  # (6, 4) position -> sensor gaps, row-major
    pd_a: Block  # (o, o) the PD's A' (row-major), then B' (o), C (o), D (1)
    pd_b: Block
    pd_c: Block
    pd_d: Block


#: Rows of the kernel's sub-step work arrays ``z`` and ``t`` (numba reads a named tuple's
#: fields, not its properties).
_Z_ROWS, _T_ROWS = SUBSTEP.width, MAGNET.width
#: The headers: one entry per block (its offset in the array that it starts).
MATRIX_INTS = lay_out(MatrixInts, **dict.fromkeys(MatrixInts._fields, 1))
MATRIX_FLOATS = lay_out(MatrixFloats, **dict.fromkeys(MatrixFloats._fields, 1))


def _sparse_columns(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ptr, row, val)``: the non-zero entries of each column of ``M``, rows ascending."""
    ptr, rows, vals = [0], [], []
    for col in range(M.shape[1]):
        nz = np.flatnonzero(M[:, col])
        rows.extend(nz.tolist())
        vals.extend(M[nz, col].tolist())
        ptr.append(len(rows))
    return np.array(ptr, dtype=np.int64), np.array(rows, dtype=np.int64), np.array(vals)


def amb_matrices(P, Mz, Gu, g, TbT, TsT, pd) -> tuple[np.ndarray, np.ndarray]:
    """The constant matrices of :func:`amb_step` as ``(floats, ints)``.

    ``P`` (16, 20) state -> magnet coordinates, ``Mz`` (26, 16) sub-step propagator rows,
    ``Gu`` (4, 16) held-command map, ``g`` (16,) held weight, ``TbT`` / ``TsT`` (6, 4)
    bearing / sensor maps, ``pd`` the PD's ``(A', B', C, D)`` of
    :func:`~vibrogym.plants.amb.dynamics.pd_step` (None without it: empty blocks).
    ``ints`` starts with the header :data:`MATRIX_INTS` (offsets into itself of the column
    pointers and rows of ``P``, ``Mz``, ``Gu``), ``floats`` with :data:`MATRIX_FLOATS`
    (offsets, as floats, of the values, ``g``, ``TbT``, ``TsT`` and the PD blocks).
    """
    ints: list[int] = []
    fl: list[float] = []
    i_head: dict[str, int] = {}
    f_head: dict[str, int] = {}
    for name, M in (("p", P), ("mz", Mz), ("gu", Gu)):
        ptr, row, val = _sparse_columns(np.asarray(M, dtype=float))
        i_head[f"{name}_ptr"] = MATRIX_INTS.width + len(ints)
        ints += ptr.tolist()
        i_head[f"{name}_row"] = MATRIX_INTS.width + len(ints)
        ints += row.tolist()
        f_head[f"{name}_val"] = MATRIX_FLOATS.width + len(fl)
        fl += val.tolist()
    dense = {
        "g": g,
        "tbt": TbT,
        "tst": TsT,
        **dict(zip(("pd_a", "pd_b", "pd_c", "pd_d"), pd or ((), (), (), ()))),
    }
    for name, block in dense.items():
        f_head[name] = MATRIX_FLOATS.width + len(fl)
        fl += np.asarray(block, dtype=float).ravel().tolist()
    return (
        np.concatenate([MATRIX_FLOATS.pack(**f_head), fl]),
        np.concatenate([MATRIX_INTS.pack(**i_head), ints]).astype(np.int64),
    )


def _sparse_product_py(out, src, src_off, mi, mf, ptr, row, val, ncols, m):
    """``out[col, :m] = sum_e src[src_off + row_e, :m] * val_e`` for ``col < ncols``: one
    column of a sparse matrix (:func:`_sparse_columns`' layout in ``mi`` / ``mf`` at the
    offsets ``ptr``, ``row``, ``val``) per output row, its non-zero terms summed in row
    order; ``src_off`` is where the matrix's rows start in ``src``. One copy (``m == 1``,
    the single env) takes a scalar sum: no vector-loop set-up per term."""
    for col in range(ncols):
        if m == 1:
            s1 = 0.0
            for e in range(mi[ptr + col], mi[ptr + col + 1]):
                s1 += src[src_off + mi[row + e], 0] * mf[val + e]
            out[col, 0] = s1
            continue
        for b in range(m):
            out[col, b] = 0.0
        for e in range(mi[ptr + col], mi[ptr + col + 1]):
            rr = src_off + mi[row + e]
            v = mf[val + e]
            for b in range(m):
                out[col, b] += src[rr, b] * v


#: :func:`_sparse_product_py` compiled and inlined into the kernel (numba), the name the
#: kernel calls.
_sparse_product = (
    numba.njit(inline="always", cache=True, nogil=True)(_sparse_product_py)
    if HAVE_NUMBA
    else _sparse_product_py
)


def _bearing_product_py(out, src, src_off, mf, off, m):
    """``out[a, :m] = sum_r src[src_off + r, :m] * mf[off + 4 r + a]`` for the 4 bearing
    axes ``a`` and the 6 position coordinates ``r`` (rows ``src_off ...`` of ``src``; a dense
    6 x 4 map stored row-major at ``off``: the bearing displacements or the sensor gaps),
    summed in ``r`` order."""
    for a in range(N_AXES):
        for b in range(m):
            out[a, b] = 0.0
        for r in range(N_POS):
            v = mf[off + r * N_AXES + a]
            for b in range(m):
                out[a, b] += src[src_off + r, b] * v


#: :func:`_bearing_product_py` compiled and inlined into the kernel (numba).
_bearing_product = (
    numba.njit(inline="always", cache=True, nogil=True)(_bearing_product_py)
    if HAVE_NUMBA
    else _bearing_product_py
)

#: :func:`vibrogym.plants.amb.dynamics.pair_residual` (the exact magnet law, the same
#: function the array-API step calls) compiled for the kernel's scalars and inlined.
_pair_residual = (
    numba.njit(inline="always", nogil=True, error_model="numpy")(pair_residual)
    if HAVE_NUMBA
    else pair_residual
)


def _amb_step(action, noise, st, c, mf, mi, obs_last, reward):
    """One control period of every copy of the AMB env (one packed row of ``st`` per copy).

    ``st``: rows of :class:`~vibrogym.plants.amb.layout.RowLayout`; ``c``: the constants
    of :class:`~vibrogym.plants.amb.layout.ConstantsLayout`
    (:meth:`vibrogym.envs.amb.AMBSpindleCore._kernel_constants`); ``mf``, ``mi``:
    :func:`amb_matrices` of the sub-step propagator of
    :class:`~vibrogym.plants.amb.simulate.AMBSimulator` (one speed for all copies), the
    bearing/sensor maps and the PD. Every index names a block of those layouts (module
    constants, compiled in as literals). Writes the newest measurement into ``obs_last``
    (n, 4) and the rewards into ``reward`` (n,); returns the reward of the last copy (the
    single env's reward). The arithmetic is that of
    :func:`vibrogym.plants.amb.dynamics.env_step` (see the module docstring).
    """
    n, width = st.shape
    nw = noise.shape[1]
    num0, g0, limit = c[CONSTANTS.num0.start], c[CONSTANTS.g0.start], c[CONSTANTS.limit.start]
    clear2, dt = c[CONSTANTS.clear2.start], c[CONSTANTS.dt.start]
    penalty, rscale = c[CONSTANTS.touchdown_penalty.start], c[CONSTANTS.reward_scale.start]
    force_noise, substeps = c[CONSTANTS.force_noise.start], int(c[CONSTANTS.substeps.start])
    has_pd, has_unb = c[CONSTANTS.has_pd.start] != 0.0, c[CONSTANTS.has_unbalance.start] != 0.0
    o = int(c[CONSTANTS.pd_order.start])
    p_ptr, p_row = mi[MATRIX_INTS.p_ptr.start], mi[MATRIX_INTS.p_row.start]
    m_ptr, m_row = mi[MATRIX_INTS.mz_ptr.start], mi[MATRIX_INTS.mz_row.start]
    u_ptr, u_row = mi[MATRIX_INTS.gu_ptr.start], mi[MATRIX_INTS.gu_row.start]
    p_val, m_val = int(mf[MATRIX_FLOATS.p_val.start]), int(mf[MATRIX_FLOATS.mz_val.start])
    u_val, g_off = int(mf[MATRIX_FLOATS.gu_val.start]), int(mf[MATRIX_FLOATS.g.start])
    tb_off, ts_off = int(mf[MATRIX_FLOATS.tbt.start]), int(mf[MATRIX_FLOATS.tst.start])
    pa_off, pb_off = int(mf[MATRIX_FLOATS.pd_a.start]), int(mf[MATRIX_FLOATS.pd_b.start])
    pc_off, pd_d = int(mf[MATRIX_FLOATS.pd_c.start]), int(mf[MATRIX_FLOATS.pd_d.start])
    ns = ROW.state.width
    # the row's blocks (ROW) and the sub-step arrays' rows (SUBSTEP, MAGNET)
    o_s, o_r, o_th, o_om = ROW.state.start, ROW.r_prev.start, ROW.theta.start, ROW.omega.start
    o_ua, o_td, o_pd, o_y = ROW.unb_amp.start, ROW.touchdown.start, ROW.pd.start, ROW.y_meas.start
    o_f, o_cmd, o_yt = ROW.force.start, ROW.command.start, ROW.y_true.start
    o_sat, o_std = ROW.saturated.start, ROW.std.start
    z_s, z_f, z_u, z_d = (
        SUBSTEP.state.start,
        SUBSTEP.force.start,
        SUBSTEP.unbalance.start,
        SUBSTEP.residual_step.start,
    )
    t_ip, t_in, t_xp = MAGNET.i_pos.start, MAGNET.i_neg.start, MAGNET.x_pos.start
    t_xn, t_lin = MAGNET.x_neg.start, MAGNET.linear.start
    pos = STATE.position.start
    B = CHUNK if n > CHUNK else n
    buf = np.empty((width, B))
    z = np.empty((_Z_ROWS, B))
    t = np.empty((_T_ROWS, B))
    held = np.empty((ns, B))
    cmd = np.empty((N_AXES, B))
    fext = np.empty((N_AXES, B))
    rp = np.empty((N_AXES, B))
    acc = np.empty(B)
    pdn = np.empty((o, B))
    frozen = np.empty(B, dtype=np.bool_)
    y4 = np.empty((N_AXES, B))
    for i0 in range(0, n, B):
        m = 1 if CHUNK == 1 else min(B, n - i0)  # (a compile-time 1 in amb_step_one)
        for b in range(m):
            for col in range(width):
                buf[col, b] = st[i0 + b, col]
        # command: action (+ the internal PD on the last measurement), about the weight current
        for a in range(N_AXES):
            sc = c[CONSTANTS.action_scale.start + a]
            for b in range(m):
                cmd[a, b] = action[i0 + b, a] * sc  # u (the total command comes below)
            if has_pd:
                xo = o_pd + a * o
                for b in range(m):
                    acc[b] = 0.0
                for k in range(o):
                    ck = mf[pc_off + k]
                    for b in range(m):
                        acc[b] += buf[xo + k, b] * ck
                dd = mf[pd_d]
                for b in range(m):
                    acc[b] += dd * buf[o_y + a, b]
                for k in range(o):
                    for b in range(m):
                        pdn[k, b] = 0.0
                    for l in range(o):
                        alk = mf[pa_off + l * o + k]
                        for b in range(m):
                            pdn[k, b] += buf[xo + l, b] * alk
                    bk = mf[pb_off + k]
                    for b in range(m):
                        pdn[k, b] = pdn[k, b] + buf[o_y + a, b] * bk
                for k in range(o):
                    for b in range(m):
                        buf[xo + k, b] = pdn[k, b]
                for b in range(m):
                    cmd[a, b] += acc[b]
            ieq = c[CONSTANTS.i_eq.start + a]
            for b in range(m):
                u = cmd[a, b]
                buf[o_cmd + a, b] = u
                v = u + ieq
                cmd[a, b] = -limit if v < -limit else (limit if v > limit else v)
                buf[o_sat + a, b] = 1.0 if abs(v) > limit else 0.0
                fext[a, b] = buf[o_f + a, b]
            if nw > NOISE.force.start + a:
                for b in range(m):
                    fext[a, b] += force_noise * noise[i0 + b, NOISE.force.start + a]
        # held inputs: Gu' cmd + g (non-zero terms in row order)
        _sparse_product(held, cmd, 0, mi, mf, u_ptr, u_row, u_val, ns, m)
        for r in range(ns):
            gr = mf[g_off + r]
            for b in range(m):
                held[r, b] += gr
        for r in range(ns):
            for b in range(m):
                z[z_s + r, b] = buf[o_s + r, b]
        for a in range(N_AXES):
            for b in range(m):
                rp[a, b] = buf[o_r + a, b]
        for j in range(substeps):
            # magnet coordinates P' s (P's rows are the state: z's state block)
            _sparse_product(t, z, z_s, mi, mf, p_ptr, p_row, p_val, _T_ROWS, m)
            for a in range(N_AXES):  # exact pair force minus its linearisation
                for b in range(m):
                    res = _pair_residual(
                        num0,
                        g0,
                        t[t_ip + a, b],
                        t[t_in + a, b],
                        t[t_xp + a, b],
                        t[t_xn + a, b],
                        t[t_lin + a, b],
                    )
                    z[z_d + a, b] = res - rp[a, b]
                    z[z_f + a, b] = res + fext[a, b]
                    rp[a, b] = res
            if has_unb:
                mid = c[CONSTANTS.mid.start + j]
                for b in range(m):
                    ang = buf[o_th, b] + buf[o_om, b] * mid
                    z[z_u, b] = buf[o_ua, b] * np.cos(ang)  # x
                    z[z_u + 1, b] = buf[o_ua, b] * np.sin(ang)  # y
            else:
                for b in range(m):
                    z[z_u, b] = 0.0
                    z[z_u + 1, b] = 0.0
            _sparse_product(t, z, 0, mi, mf, m_ptr, m_row, m_val, ns, m)  # s_next = Mz' z + held
            for col in range(ns):
                for b in range(m):
                    z[z_s + col, b] = t[col, b] + held[col, b]
        # touchdown (copies already down keep their state and residual: frozen)
        _bearing_product(t, z, z_s + pos, mf, tb_off, m)  # bearing displacements, new state
        for b in range(m):
            frozen[b] = buf[o_td, b] != 0.0
        for r in range(ns):
            for b in range(m):
                buf[o_s + r, b] = buf[o_s + r, b] if frozen[b] else z[z_s + r, b]
        for a in range(N_AXES):
            for b in range(m):
                buf[o_r + a, b] = buf[o_r + a, b] if frozen[b] else rp[a, b]
        for b in range(m):
            left = 0.0
            left += t[AXIS.x_left, b] * t[AXIS.x_left, b]
            left += t[AXIS.y_left, b] * t[AXIS.y_left, b]
            right = 0.0
            right += t[AXIS.x_right, b] * t[AXIS.x_right, b]
            right += t[AXIS.y_right, b] * t[AXIS.y_right, b]
            if not frozen[b] and max(left, right) >= clear2:
                buf[o_td, b] = 1.0
        for b in range(m):
            buf[o_th, b] += buf[o_om, b] * dt
        # measurement and reward
        _bearing_product(y4, buf, o_s + pos, mf, ts_off, m)  # sensor gaps of the new state
        for b in range(m):
            acc[b] = 0.0
        for a in range(N_AXES):
            qa, ra = c[CONSTANTS.qd.start + a], c[CONSTANTS.rd.start + a]
            for b in range(m):
                buf[o_yt + a, b] = y4[a, b]
                buf[o_y + a, b] = y4[a, b]
            if nw > NOISE.sensor.start + a:
                for b in range(m):
                    buf[o_y + a, b] += buf[o_std, b] * noise[i0 + b, NOISE.sensor.start + a]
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


#: Fingerprint of what the kernel compiles in from other modules: numba's cache checks
#: only this file, so a changed layout or magnet law must name a new cache entry.
_CACHE_KEY = hashlib.sha256(
    repr(
        (
            ROW,
            CONSTANTS,
            SUBSTEP,
            MAGNET,
            NOISE,
            AXIS,
            STATE,
            MATRIX_INTS,
            MATRIX_FLOATS,
            pair_residual.__code__.co_code,
            pair_residual.__code__.co_consts,
        )
    ).encode()
).hexdigest()[:12]


def _compile(chunk: int, name: str):
    """``_amb_step`` compiled with the chunk size ``chunk`` as a compile-time constant (its
    own module globals): with ``chunk = 1`` every loop over the chunk has one iteration
    known to the compiler, which removes them (the single env's kernel). The cache entry
    is named by :data:`_CACHE_KEY`."""
    if not HAVE_NUMBA:
        return None
    fn = types.FunctionType(_amb_step.__code__, {**_amb_step.__globals__, "CHUNK": chunk}, name)
    fn.__qualname__ = f"{name}_{_CACHE_KEY}"
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


#: The kernel over any number of copies (chunks of :data:`CHUNK`).
amb_step = _compile(CHUNK, "amb_step")
#: The same kernel for exactly one copy (the single env; same arithmetic, no chunk loops).
amb_step_one = _compile(1, "amb_step_one")
