"""The linear step, written once against the array API, and a functional API on top of it.

The linear structural envs (``vibrogym/InvertedL-v1``, ``vibrogym/ViscoelasticBeam-v1``)
simulate the zero-order-hold discretization of their plant,

.. math::

    x_{k+1} = A_d x_k + B_d u_k + E_d f_k, \\qquad
    y_{k+1} = C x_{k+1} + D u_k + F f_k, \\qquad u_k = s \\,\\mathrm{clip}(a_k, -1, 1),

with ``a`` the normalised action, ``s`` the actuator scale (V per unit action), ``f`` the
scalar tip force (N), the first ``p`` of the ``q`` outputs measured with additive sensor
noise and pushed into an observation window, and the reward

.. math::

    r_k = w^T [y_{k+1}; u_k]^{\\circ 2}

(``w`` the negative, ``dt``-scaled diagonal cost weights, the LQ cost ``y'Qy + u'Ru``).

**One definition.** :func:`stacked_matrix`, :func:`stacked_product`, :func:`push_window`,
:func:`quadratic_reward` and their composition :func:`linear_step` are written against the
array-API namespace (``array_api_compat.array_namespace``), so that the same code runs on
numpy arrays (:class:`~vibrogym.envs.stacked.StackedLinearCore`, with optional ``out=``
buffers that keep the numpy hot path allocation-free) and on torch tensors
(:mod:`vibrogym.envs.torch_backend`, out-of-place, hence differentiable). The compiled
single-env kernel :func:`vibrogym.envs.fast.linear_step_one` is a fast path only; a test
holds it equal to :func:`linear_step` (``tests/test_torch_equivalence.py``).

Work arrays are *feature-major*: one column per copy, ``inp = [a; f; x]`` of shape
``(m + 1 + nx, n)`` and ``out = [x'; y; u]`` of shape ``(nx + q + m, n)``.

**Functional API** (for users who write their own loops, e.g. back-propagation through
time)::

    params = linear_params("vibrogym/InvertedL-v1", xp=torch)   # or an env
    state = initial_state(params, x0)                            # x0 (n, nx)
    state, obs, reward = step(params, state, action, noise)      # one control period

All arrays are copy-major there (``(n, ...)``); units: ``x`` the simulation state (the
env's ``oracle_state`` units: modal coordinates, filter states), ``action`` normalised to
[-1, 1] (saturated), ``noise`` standard normals (scaled by ``params.sensor_std``, the
measured outputs' units), ``force`` N, ``reward`` the env's reward (negative LQ cost per step).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np
from array_api_compat import array_namespace

from vibrogym.errors import ParameterError, ShapeError


# -- the definition (feature-major; numpy and torch) -------------------------------------
_NAMESPACES: dict = {}


def _namespace(a):
    """``array_namespace(a)``, cached per array type (the lookup costs tens of microseconds,
    more than a step's arithmetic on small batches)."""
    xp = _NAMESPACES.get(type(a))
    if xp is None:
        xp = _NAMESPACES[type(a)] = array_namespace(a)
    return xp


def _device(a):
    """The array's device (None for numpy, whose namespace takes ``device=None``)."""
    return None if isinstance(a, np.ndarray) else a.device


def stacked_matrix(AdT, BdT, EdT, CT, DT, FT, scale):
    """The stacked matrix ``M`` with ``[a, f, x] @ M = [x', y, u]`` (row form).

    ``AdT`` ... ``FT`` are the transposed discrete matrices (``Ed``, ``F`` of the single
    force column), ``scale`` (m,) physical units per unit action. Rows ``[a (m), f (1),
    x (nx)]``, columns ``[x' (nx), y (q), u (m)]``:

    .. math::

        M = \\begin{bmatrix} s B_d^T & s (B_d^T C^T + D^T) & \\mathrm{diag}(s) \\\\
                             E_d^T & E_d^T C^T + F^T & 0 \\\\
                             A_d^T & A_d^T C^T & 0 \\end{bmatrix}

    Returns an array of the inputs' namespace (numpy: read-only); differentiable in torch.
    """
    xp = array_namespace(AdT, BdT, EdT, CT, DT, FT)
    nx, m, q = AdT.shape[0], BdT.shape[0], CT.shape[1]
    dt, dev = AdT.dtype, _device(AdT)
    s = xp.reshape(xp.asarray(scale, dtype=dt, device=dev), (m, 1))
    top = xp.concat([s * BdT, s * (BdT @ CT + DT), xp.eye(m, dtype=dt, device=dev) * s], axis=1)
    force = xp.reshape(xp.concat([EdT[0], EdT[0] @ CT + FT[0]]), (1, nx + q))
    state = xp.concat([AdT, AdT @ CT], axis=1)
    bottom = xp.concat(
        [xp.concat([force, state], axis=0), xp.zeros((nx + 1, m), dtype=dt, device=dev)], axis=1
    )
    M = xp.concat([top, bottom], axis=0)
    if isinstance(M, np.ndarray):
        M.flags.writeable = False
    return M


def stacked_product(MT, inp, *, groups=None, out=None):
    """``out = MT @ inp``: ``[x'; y; u]`` of every copy (feature-major, columns = copies).

    ``MT`` (nx + q + m, m + 1 + nx) the transposed :func:`stacked_matrix`; ``groups``
    None (all copies share ``MT``) or a list of ``(MT_g, cols_g)``: copies ``cols_g`` use
    ``MT_g`` (``MT`` is then unused). ``cols_g``: integer indices with ``out`` (numpy, in
    place: only those columns are computed), boolean ``(n,)`` masks without it (every
    group's product over all columns, selected with ``where``: out-of-place, differentiable).
    """
    if out is not None:
        if groups is None:
            np.matmul(MT, inp, out=out)
        else:
            for MT_g, cols in groups:
                out[:, cols] = MT_g @ inp[:, cols]
        return out
    if groups is None:
        return MT @ inp
    xp = _namespace(inp)
    result = None
    for MT_g, mask in groups:
        part = MT_g @ inp
        result = part if result is None else xp.where(mask, part, result)
    return result


def shift_window(window):
    """Drop the oldest sample of a numpy observation window ``(n, W, p)`` in place, so that
    its last row can take the new one (the in-place half of :func:`push_window`; the AMB
    kernel writes that row itself)."""
    if window.shape[1] > 1:
        window[:, :-1] = window[:, 1:]
    return window


def push_window(window, meas_T, noise_T=None, *, last_T=None):
    """The observation window after appending the noisy sample ``meas + noise``.

    ``window`` (n, W, p) oldest sample first, in its own dtype (the envs: float32);
    ``meas_T`` (p, n) noise-free measured outputs, ``noise_T`` (p, n) scaled sensor noise
    or None. The sum is formed in the outputs' dtype and rounded once to the window's.
    With ``last_T`` (numpy: ``window[:, -1].T``) the window is shifted in place and returned;
    without it a new window is returned (out-of-place, differentiable).
    """
    if last_T is not None:
        shift_window(window)
        np.add(meas_T, noise_T, out=last_T)
        return window
    xp = _namespace(window)
    sample = meas_T if noise_T is None else meas_T + noise_T
    newest = xp.astype(xp.permute_dims(sample, (1, 0)), window.dtype)[:, None, :]
    return xp.concat([window[:, 1:], newest], axis=1)


def quadratic_reward(weights, yu, *, sq=None):
    """``weights @ yu**2``: the reward of every copy from ``yu`` ((q + m, n), ``[y; u]``)
    and the reward weights (q + m,); ``sq`` an optional numpy work buffer like ``yu``."""
    if sq is not None:
        return weights @ np.square(yu, out=sq)
    return weights @ (yu * yu)


def linear_step(
    MT,
    inp,
    weights,
    window,
    noise_T,
    *,
    nx: int,
    p: int,
    groups=None,
    between=None,
    out=None,
    last_T=None,
    sq=None,
):
    """One step of every copy: product, events, measurement window, reward.

    Parameters
    ----------
    MT, inp, groups : as :func:`stacked_product` (``inp = [a; f; x]``, ``a`` already
        saturated and in [-1, 1]).
    weights : (q + m,) reward weights (:func:`quadratic_reward`).
    window, noise_T : as :func:`push_window`.
    nx, p : state size, number of measured outputs (the first ``p`` of ``y``).
    between : None or a function ``out -> out`` run after the product (e.g. the payload
        change of the inverted-L env, which re-projects the state and recomputes ``y``;
        the measurement and the reward see its result).
    out, last_T, sq : optional numpy buffers (in-place hot path, see the pieces).

    Returns
    -------
    out : (nx + q + m, n) ``[x'; y; u]``.
    window : the new observation window (the same array when updated in place).
    reward : (n,) ``weights @ [y; u]**2``.
    """
    out = stacked_product(MT, inp, groups=groups, out=out)
    if between is not None:
        out = between(out)
    window = push_window(window, out[nx : nx + p], noise_T, last_T=last_T)
    return out, window, quadratic_reward(weights, out[nx:], sq=sq)


# -- the functional API (copy-major) -----------------------------------------------------
@dataclass(frozen=True)
class LinearParams:
    """Everything :func:`step` needs: one discrete plant model and the task's constants.

    Attributes
    ----------
    Ad, Bd, Ed, C, D, F : the ZOH model at ``dt`` (state units of the env; inputs V,
        force N; outputs in the env's output units, e.g. V or microstrain and m), arrays
        of one namespace (numpy or torch; torch tensors may require grad).
    scale : (m,) V per unit normalised action.
    weights : (q + m,) reward weights per squared ``[y, u]`` (negative; ``dt``-scaled).
    sensor_std : (p,) sensor noise standard deviation (the measured outputs' units).
    obs_scale : (W * p,) physical units per unit observation entry.
    p, window, dt : measured outputs, observation window (samples), control period (s).
    MT : the transposed stacked matrix (:func:`stacked_matrix`); built by
        :func:`prepare` (else on every :func:`step`, which keeps a parameter's gradient
        path explicit). It is not recomputed by ``dataclasses.replace``: after replacing a
        matrix of prepared parameters, call :func:`prepare` again.
    """

    Ad: Any
    Bd: Any
    Ed: Any
    C: Any
    D: Any
    F: Any
    scale: Any
    weights: Any
    sensor_std: Any
    obs_scale: Any
    p: int
    window: int
    dt: float
    MT: Any = field(default=None, repr=False)

    @property
    def nx(self) -> int:
        return self.Ad.shape[0]

    @property
    def m(self) -> int:
        return self.Bd.shape[1]


class LinearState(NamedTuple):
    """``x`` (n, nx) simulation state; ``window`` (n, W, p) the last W measured samples."""

    x: Any
    window: Any


def transposed_stacked(params: LinearParams):
    """``MT`` of ``params`` (:func:`stacked_matrix` transposed), in their namespace."""
    if params.MT is not None:
        return params.MT
    xp = _namespace(params.Ad)
    AdT, BdT, EdT, CT, DT, FT = (
        xp.permute_dims(a, (1, 0))
        for a in (params.Ad, params.Bd, params.Ed, params.C, params.D, params.F)
    )
    return xp.permute_dims(stacked_matrix(AdT, BdT, EdT, CT, DT, FT, params.scale), (1, 0))


def prepare(params: LinearParams) -> LinearParams:
    """``params`` with ``MT`` built once (faster loops; gradients w.r.t. the model matrices
    then flow through that one ``MT``: rebuild it after each optimiser step)."""
    return replace(params, MT=transposed_stacked(replace(params, MT=None)))


def linear_params(
    env_or_id, *, xp=np, dtype=None, device=None, model: int = 0, **config
) -> LinearParams:
    """The :class:`LinearParams` of a linear env (``vibrogym/InvertedL-v1``,
    ``vibrogym/ViscoelasticBeam-v1``).

    Parameters
    ----------
    env_or_id : an env id (made with ``config``, one copy) or a linear env (single, vector
        or torch vector env; wrappers are looked through).
    xp : ``numpy`` (default) or ``torch`` (any array-API namespace with ``asarray``).
    dtype, device : of the arrays (default: float64, the namespace's default device).
    model : which of the env's discrete models (``0``: the env's nominal configuration; the
        inverted-L adds one per payload it has met).

    An env with ``obs_actions=True`` is refused (:class:`~vibrogym.errors.ParameterError`:
    :func:`step`'s observation is the sensor window only).

    The model is the simulation's (the env's hidden truth: all simulated modes, privileged
    like ``oracle_model``), in the units of the env's outputs; ``sensor_std`` is copy 0's
    sensor noise of its current episode (an env made from an id is reset first: its default
    scenario's noise).
    """
    from vibrogym.envs.stacked import StackedLinearCore

    if isinstance(env_or_id, str):
        import gymnasium as gym

        env_or_id = gym.make(env_or_id, **config)
        env_or_id.reset(seed=0)  # the default scenario's sensor noise
    elif config:
        raise ParameterError(f"config {sorted(config)} is only taken with an env id")
    core = getattr(env_or_id.unwrapped, "core", None)
    core = getattr(core, "host", core)  # the torch backend's numpy core
    if not isinstance(core, StackedLinearCore):
        from vibrogym.envs.catalog import ENVS

        raise ParameterError(
            f"env {env_or_id!r} is not a linear vibrogym env (one of "
            f"{[e.id for e in ENVS if e.linear]})"
        )
    if core.window.m:
        raise ParameterError(
            "obs_actions = True is not supported by the functional API "
            "(vibrogym.envs.functional): its LinearState holds no action history; feed your "
            "own past actions to your policy, or use the torch vector env (backend='torch'), "
            "which supports it"
        )
    mats = core.discrete_matrices(model)
    dt_ = dtype if dtype is not None else (xp.float64 if hasattr(xp, "float64") else None)

    def arr(a):
        return xp.asarray(np.array(a, dtype=float), dtype=dt_, device=device)

    om = core.obs_map
    Ad, Bd, Ed, C, D, F = (arr(mats[k]) for k in ("Ad", "Bd", "Ed", "C", "D", "F"))
    return LinearParams(
        Ad,
        Bd,
        Ed,
        C,
        D,
        F,
        scale=arr(core.action_scale),
        weights=arr(core.reward_weights),
        sensor_std=arr(np.full(core.p, float(core.noise_std[0, 0]))),
        obs_scale=arr(om.scale),
        p=core.p,
        window=core.window.window,
        dt=float(core.dt),
    )


def initial_state(params: LinearParams, x0, *, force=None) -> LinearState:
    """The state at rest at ``x0`` ((n, nx)): the window holds zeros and, newest, the
    noise-free measured outputs ``C x0 + F f`` (the envs' reset; ``force`` (n,) N or None)."""
    xp = _namespace(x0)
    if x0.ndim != 2 or x0.shape[1] != params.nx:
        raise ShapeError(f"x0 has shape {tuple(x0.shape)}, expected (n, {params.nx})")
    y = x0 @ xp.permute_dims(params.C[: params.p], (1, 0))
    if force is not None:
        y = y + force[:, None] * params.F[: params.p, 0]
    n = x0.shape[0]
    zeros = xp.zeros((n, params.window - 1, params.p), dtype=x0.dtype, device=_device(x0))
    return LinearState(x0, xp.concat([zeros, y[:, None, :]], axis=1))


def step(params: LinearParams, state: LinearState, action, noise=None, force=None):
    """One control period of ``n`` copies (copy-major; see the module docstring).

    Parameters
    ----------
    params : :class:`LinearParams` (:func:`linear_params`).
    state : :class:`LinearState` (:func:`initial_state`).
    action : (n, m) normalised actions (clipped to [-1, 1], as the amplifier saturates;
        the gradient is zero beyond the limit).
    noise : (n, p) standard normals of the sensor noise, or None (noise-free).
    force : (n,) tip force held over the period (N), or None (no force).

    Returns
    -------
    state : the next :class:`LinearState` (the window in ``state.window``'s dtype).
    obs : (n, W * p) the observation (the window divided by ``params.obs_scale``).
    reward : (n,) the env's reward.

    Out-of-place throughout: differentiable with respect to every input array and every
    array of ``params`` (torch autograd).
    """
    xp = _namespace(state.x)
    x, n, nx = state.x, state.x.shape[0], params.nx
    a = xp.clip(action, -1.0, 1.0)
    f = (
        xp.zeros((1, n), dtype=x.dtype, device=_device(x))
        if force is None
        else xp.reshape(force, (1, n))
    )
    inp = xp.concat(
        [xp.permute_dims(xp.astype(a, x.dtype), (1, 0)), f, xp.permute_dims(x, (1, 0))], axis=0
    )
    noise_T = None if noise is None else xp.permute_dims(noise * params.sensor_std, (1, 0))
    out, window, reward = linear_step(
        transposed_stacked(params), inp, params.weights, state.window, noise_T, nx=nx, p=params.p
    )
    obs = xp.reshape(window, (n, -1)) / xp.astype(params.obs_scale, window.dtype)
    return LinearState(xp.permute_dims(out[:nx], (1, 0)), window), obs, reward
