"""One linear step definition: the numba kernel, the functional API (numpy and torch) and the
torch backend against the numpy envs.

Independent computations and tolerances:

* the compiled single-copy kernel (:func:`vibrogym.envs.fast.linear_step_one`, its own loops)
  against :func:`vibrogym.envs.functional.linear_step` on random data: 1e-12 relative (the
  same sums in another order; float64 rounding is ~1e-16 per term, 20 terms);
* :func:`vibrogym.envs.functional.step` against the numpy env (its states with
  ``expose_state=True``, rewards, observations) through impulses and saturated actions,
  the env's own force fed back from ``info["excitation_force"]``: 1e-9 relative (the
  brief's bound; the product is associated as in the env, ``C (Ad x)`` as ``(C Ad) x``,
  so the measured difference is ~1e-15);
* the torch backend with actions that require grad (the autograd path, CPU, float64)
  against the numpy vector env through each env's contract episode (random force, its
  events: the inverted-L's payload change) and saturation: 1e-9 relative.

The envs: every linear entry of :mod:`vibrogym.envs.catalog`.
"""

import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401  (registers the envs)
from catalog_cases import LINEAR, contract_case
from vibrogym.envs import fast
from vibrogym.envs.functional import (
    initial_state,
    linear_params,
    linear_step,
    prepare,
    stacked_matrix,
    step,
)


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("window", [1, 3])
def test_numba_kernel_equals_the_definition(window):
    rng = np.random.default_rng(0)
    nx, m, q, p = 7, 2, 3, 2
    mats = [rng.normal(size=s) for s in ((nx, nx), (m, nx), (1, nx), (nx, q), (m, q), (1, q))]
    MT = np.ascontiguousarray(stacked_matrix(*mats, np.array([3.0, 5.0])).T)
    width = m + 1 + nx + q + m
    src, dst = rng.normal(size=(width, 1)), np.zeros((width, 1))
    a, noise, scale = rng.uniform(-1, 1, m), rng.normal(size=p + 1), rng.uniform(0.1, 1, p + 1)
    win = rng.normal(size=(1, window, p)).astype(np.float32)
    w = -rng.uniform(size=q + m)
    inp = src[: m + 1 + nx].copy()
    inp[:m, 0] = a
    out, win_def, r_def = linear_step(
        MT, inp, w, win.copy(), (noise[:p] * scale[:p])[:, None], nx=nx, p=p
    )
    kernel = fast.linear_step_one or fast._linear_step_one  # compiled when numba is installed
    r = kernel(a, noise, scale, src, dst, MT, win[0], w)
    assert _rel(dst[m + 1 :], out) < 1e-12
    assert _rel(r, r_def) < 1e-12
    np.testing.assert_allclose(win, win_def, rtol=1e-6)  # float32 window, one rounding


def _env_run(env_id, steps, scenario):
    env = gym.make(env_id, expose_state=True, obs_window=2, scenario=scenario, sensor_noise_std=0.0)
    obs, info = env.reset(seed=1)
    acts = np.random.default_rng(2).uniform(-1.3, 1.3, (steps,) + env.action_space.shape)
    rec = {"x0": info["state"], "obs0": obs, "x": [], "obs": [], "reward": [], "force": []}
    for a in acts:
        obs, r, _, _, info = env.step(a)
        for k, v in (
            ("x", info["state"]),
            ("obs", obs),
            ("reward", r),
            ("force", info["excitation_force"]),
        ):
            rec[k].append(v)
    return env, acts, {k: np.array(v) for k, v in rec.items()}


@pytest.mark.parametrize("env_id", LINEAR)
@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_functional_step_reproduces_the_env(env_id, backend):
    scenario = {
        "excitation": [
            {"kind": "impulse", "time": 0.02, "amplitude": 0.002},
            {"kind": "initial_deflection", "amplitude": 0.001},
        ]
    }
    env, acts, rec = _env_run(env_id, 120, scenario)
    if backend == "torch":
        xp = pytest.importorskip("torch")
        conv = xp.as_tensor
    else:
        xp, conv = np, np.asarray
    params = prepare(linear_params(env, xp=xp))
    state = initial_state(params, conv(rec["x0"][None]))
    # the env's reset observation (float32 window) is the functional one rounded to float32
    obs0 = np.asarray(state.window, dtype=np.float32).reshape(1, -1) / params.obs_scale.tolist()
    assert _rel(obs0, rec["obs0"][None]) < 1e-6
    for k, a in enumerate(acts):
        state, obs, r = step(params, state, conv(a[None]), force=conv(np.array([rec["force"][k]])))
        assert _rel(np.asarray(state.x)[0], rec["x"][k]) < 1e-9, k
        assert _rel(np.asarray(r)[0], rec["reward"][k]) < 1e-9, k
        assert _rel(np.asarray(obs)[0], rec["obs"][k]) < 1e-6, k


@pytest.mark.parametrize("env_id", LINEAR)
def test_torch_autograd_path_equals_numpy(env_id):
    """The env's contract episode (random excitation, its events: the inverted-L's payload
    change) with actions that require grad."""
    torch = pytest.importorskip("torch")
    kw = dict(contract_case(env_id)[0], expose_state=True, vectorization_mode="vector_entry_point")
    vn = gym.make_vec(env_id, 3, **kw)
    vt = gym.make_vec(env_id, 3, backend="torch", **kw)
    vn.reset(seed=5)
    vt.reset(seed=5)
    acts = np.random.default_rng(4).uniform(-1.3, 1.3, (60,) + vn.action_space.shape)
    for a in acts:
        at = torch.tensor(a, requires_grad=True)
        on, rn, _, _, inn = vn.step(a)
        ot, rt, _, _, int_ = vt.step(at)
        assert rt.requires_grad
        assert _rel(rt.detach(), rn) < 1e-9
        assert _rel(int_["state"].detach(), inn["state"]) < 1e-9
        assert _rel(ot.detach(), on) < 1e-6
