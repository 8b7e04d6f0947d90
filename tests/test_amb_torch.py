"""The differentiable torch AMB (envs/amb_torch.py, envs/amb_functional.py) against numpy and
against finite differences.

Tolerances: torch (CPU, float64) and numpy run the same definition
(:mod:`vibrogym.plants.amb.dynamics`) with different BLAS summation orders, so they agree to
rounding amplified by the unstable open loop over the episode: 1e-9 relative is the issue's
bound (measured about 1e-14). Gradients: central differences in float64 have a truncation
error ~ h^2 f''' and a rounding error ~ eps f / h; with the steps below both are below 1e-7
relative, and 1e-5 relative is asserted.
"""

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")

import vibrogym  # noqa: E402,F401  (registers the envs)
from vibrogym.envs.amb_functional import amb_params, reset, step  # noqa: E402
from vibrogym.envs.amb_torch import AMBTorchVectorEnv  # noqa: E402

SCENARIO = {"name": "unbalance", "force_steps": [{"time": 0.01, "force": [0.5, 0.0, -1.0, 0.0]}]}


def _pair(n, **kw):
    make = dict(vectorization_mode="vector_entry_point", episode_length_s=0.03, **kw)
    return (
        gym.make_vec("vibrogym/AMBSpindle-v1", n, backend="torch", **make),
        gym.make_vec("vibrogym/AMBSpindle-v1", n, **make),
    )


@pytest.mark.parametrize(
    "kw",
    [
        {"scenario": SCENARIO, "force_noise_n": 0.05},
        {"internal_controller": False, "obs_window": 2},
    ],
)
def test_torch_trajectories_equal_numpy(kw):
    """Unbalance at 6000 rpm, a force step, process and sensor noise, +-1.3 actions
    (clipped: saturated amplifiers), touchdowns and autoresets: states, gaps, commands and
    rewards of every copy within 1e-9 relative of the numpy vector env's."""
    n = 3
    tv, nv = _pair(n, **kw)
    tv.reset(seed=4)
    nv.reset(seed=4)
    acts = np.random.default_rng(1).uniform(-1.3, 1.3, (150, n, 4))
    touchdowns = saturations = 0
    for a in acts:
        o1, r1, t1, tr1, i1 = tv.step(torch.from_numpy(a))
        o2, r2, t2, tr2, i2 = nv.step(a)
        np.testing.assert_array_equal(t1.numpy(), t2)
        np.testing.assert_array_equal(tr1.numpy(), tr2)
        np.testing.assert_allclose(r1.detach().numpy(), r2, rtol=1e-9, atol=1e-12)
        for key in ("gap_true", "current_command", "coil_current"):
            ref = i2[key]
            np.testing.assert_allclose(
                i1[key].detach().numpy(), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max()
            )
        np.testing.assert_array_equal(i1["current_saturated"].numpy(), i2["current_saturated"])
        s1, s2 = tv.unwrapped.core.state.s.detach().numpy(), nv.unwrapped.core.sim.state
        scale = np.abs(s2).max(axis=0) + 1e-300  # per state: relative to its largest copy
        assert (np.abs(s1 - s2) <= 1e-9 * scale).all(), np.abs(s1 - s2).max(axis=0) / scale
        np.testing.assert_allclose(o1.detach().numpy(), o2, rtol=1e-6, atol=1e-6)  # float32
        touchdowns += int(t2.sum())
        saturations += int(i2["current_saturated"].sum())
    assert touchdowns >= 2 and saturations > 50


def _loss(params, offset, actions, n_steps):
    state = reset(params, offset)
    loss = 0.0
    noise = torch.zeros((offset.shape[0], 0), dtype=torch.float64)
    for k in range(n_steps):
        state, obs, reward = step(params, state, actions[k], noise)
        loss = loss - reward.sum() + 1e-3 * (obs**2).sum()
    return loss


def test_gradients_match_finite_differences():
    """d loss / d (actions, start offsets, magnet force constant k) by autograd against
    central differences, through 40 steps of the closed loop with the exact magnet law and
    one saturated current channel (its clip passes no gradient to the coil current)."""
    k0 = float(amb_params().force_constant)
    n, steps = 2, 40

    def run(k, offset, actions):
        return _loss(amb_params(force_constant=k), offset, actions, steps)

    k = torch.tensor(k0, dtype=torch.float64, requires_grad=True)
    offset = torch.tensor(
        [[30e-6, -20e-6, 40e-6, 10e-6], [0.0, 5e-6, -15e-6, 25e-6]],
        dtype=torch.float64,
        requires_grad=True,
    )
    base = np.random.default_rng(0).uniform(-0.3, 0.3, (steps, n, 4))
    base[:, 1, 2] = 0.9  # 0.45 A + the weight current: saturated at 0.5 A all along
    actions = torch.tensor(base, requires_grad=True)
    run(k, offset, actions).backward()

    def fd(make, h):
        with torch.no_grad():
            return (float(run(*make(h))) - float(run(*make(-h)))) / (2 * h)

    kk, oo, aa = k.detach(), offset.detach(), actions.detach()
    h_k = 1e-6 * k0
    assert float(k.grad) == pytest.approx(fd(lambda h: (kk + h, oo, aa), h_k), rel=1e-5)
    for i, j in ((0, 0), (1, 3)):
        e = torch.zeros_like(oo)
        e[i, j] = 1.0
        got = float(offset.grad[i, j])
        assert got == pytest.approx(fd(lambda h: (kk, oo + h * e, aa), 1e-9), rel=1e-5)
    # action step 1e-4: the loss is ~140, so a quotient over 2h carries ~eps * 140 / (2h) of
    # rounding (1.5e-8 at h = 1e-6: 2e-5 of the smallest gradient here, 7.9e-4, which
    # failed rel 1e-5 on an AMD EPYC); at 1e-4 rounding is 1.5e-10 and the truncation error
    # measured below 1e-8 relative
    for t, i, j in ((0, 0, 1), (10, 1, 0), (39, 0, 3), (5, 1, 2)):
        e = torch.zeros_like(aa)
        e[t, i, j] = 1.0
        got = float(actions.grad[t, i, j])
        assert got == pytest.approx(fd(lambda h: (kk, oo, aa + h * e), 1e-4), rel=1e-5, abs=1e-12)
    assert float(k.grad) != 0.0 and float(offset.grad.abs().min()) > 0.0


def test_env_backward_reaches_actions_state_and_parameters_and_detach_cuts():
    i0 = torch.tensor(0.5, dtype=torch.float64, requires_grad=True)
    env = AMBTorchVectorEnv(2, bias_current=i0, scenario="unbalance", episode_length_s=0.04)
    env.reset(seed=0)
    core = env.unwrapped.core
    (params,) = env.model_parameters(requires_grad=True)  # k, i0, g0 as new leaves
    k = params["force_constant"]
    assert params["bias_current"].item() == i0.item()  # the value given to the env
    s0 = core.state.s.clone().requires_grad_()
    env.set_state(s0)
    first = torch.full((2, 4), 0.1, dtype=torch.float64, requires_grad=True)
    later = torch.full((2, 4), -0.1, dtype=torch.float64, requires_grad=True)
    loss = -env.step(first)[1].sum()
    for _ in range(20):
        loss = loss - env.step(later)[1].sum()
    loss.backward()
    i0 = params["bias_current"]
    for g in (first.grad, later.grad, s0.grad, i0.grad, k.grad):
        assert g is not None and torch.isfinite(g).all() and g.abs().sum() > 0
    env.unwrapped.detach()  # truncated BPTT: the next loss no longer reaches `first`
    first.grad = i0.grad = None
    nxt = torch.zeros((2, 4), dtype=torch.float64, requires_grad=True)
    loss2 = -env.step(nxt)[1].sum()
    loss2 = loss2 - env.step(nxt)[1].sum()
    loss2.backward()  # (a second backward: the parameters' graph was rebuilt by detach)
    assert first.grad is None and s0.grad is not None
    assert nxt.grad is not None and nxt.grad.abs().sum() > 0 and i0.grad is not None
