"""Gradients through the linear envs (torch, CPU, float64) against central differences.

Check: for an input ``theta`` (actions, initial state, model matrices) and a random direction
``v`` (standard normals times ``|theta|`` entrywise), the autograd directional derivative ``grad L . v`` equals the central difference
``(L(theta + eps v) - L(theta - eps v)) / (2 eps)`` to 1e-6 relative. Error budget: the
losses are quadratic in the actions and the initial state (the central difference is exact
up to rounding, ~1e-16 * |L| / (eps |dL|) ~ 1e-9 here) and polynomials in the model
matrices (truncation ~eps^2 |L'''| / |L'| ~ 1e-10 with the relative step 1e-6 used).
Saturated entries (|a| = 1.3) have zero derivative on both sides of the perturbation.
"""

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")

import vibrogym  # noqa: E402,F401  (registers the envs)
from catalog_cases import LINEAR, contract_case  # noqa: E402
from vibrogym.envs.functional import initial_state, linear_params, step  # noqa: E402

RTOL = 1e-6


@pytest.fixture(autouse=True)
def _one_thread():
    """One torch thread: these tiny products only lose from threading on a shared machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _directional_check(loss_fn, inputs: dict, seed: int = 0):
    """Autograd vs central differences along a random direction, per named input."""
    leaves = {k: v.detach().clone().requires_grad_(True) for k, v in inputs.items()}
    loss = loss_fn(**leaves)
    grads = torch.autograd.grad(loss, list(leaves.values()))
    gen = torch.Generator().manual_seed(seed)
    for (name, x), g in zip(leaves.items(), grads):
        v = torch.randn(x.shape, generator=gen, dtype=x.dtype) * x.detach().abs()
        eps = 1e-6  # relative to each entry (the matrices' entries span many decades)
        with torch.no_grad():
            hi = loss_fn(**{**inputs, name: inputs[name] + eps * v})
            lo = loss_fn(**{**inputs, name: inputs[name] - eps * v})
        fd = float(hi - lo) / (2 * eps)
        ad = float((g * v).sum())
        assert ad != 0.0, name
        assert abs(ad - fd) <= RTOL * abs(fd), (name, ad, fd)


@pytest.mark.parametrize("env_id", LINEAR)
def test_functional_gradients_actions_state_matrices(env_id):
    env = gym.make(env_id, scenario="initial_deflection", obs_window=3, expose_state=True)
    _, info = env.reset(seed=0)
    params = linear_params(env, xp=torch)
    steps, n, m = 40, 2, params.m
    gen = torch.Generator().manual_seed(1)
    acts = torch.rand((steps, n, m), generator=gen, dtype=torch.float64) * 1.6 - 0.8
    acts[3, 0, 0] = 1.3  # a saturated entry
    noise = torch.randn((steps, n, params.p), generator=gen, dtype=torch.float64)
    force = torch.zeros((steps, n), dtype=torch.float64)
    force[5] = 0.2  # an impulse (N over one period)
    x0 = torch.as_tensor(np.tile(info["state"], (n, 1)))

    def loss(actions, x0, Ad, Bd, C):
        p = type(params)(**{**params.__dict__, "Ad": Ad, "Bd": Bd, "C": C})
        state = initial_state(p, x0)
        total = 0.0
        for k in range(steps):
            state, obs, r = step(p, state, actions[k], noise[k], force[k])
            total = total - r.sum() / params.dt + 1e-3 * obs.square().sum()
        return total

    _directional_check(
        loss, {"actions": acts, "x0": x0, "Ad": params.Ad, "Bd": params.Bd, "C": params.C}
    )


def _env_loss(venv, seed, actions, x0, Ad):
    """-(sum of rewards) / dt of one run of the torch vector env from state ``x0`` with the
    nominal model's ``Ad`` replaced (``model_parameters`` entries are what it simulates)."""
    venv.reset(seed=seed)
    venv.unwrapped.model_parameters()[0]["Ad"] = Ad
    venv.unwrapped.detach()  # rebuild the stacked matrices from the parameters
    venv.unwrapped.set_state(x0)
    total = 0.0
    for a in actions:
        _, r, *_ = venv.step(a)
        total = total - r.sum()
    return total / venv.unwrapped.core.dt


@pytest.mark.parametrize("env_id", LINEAR)
def test_env_gradients_through_a_whole_episode(env_id):
    """The env's contract episode (random excitation and its events, the inverted-L's
    payload change) from a state the excitation has moved."""
    venv = gym.make_vec(
        env_id,
        2,
        vectorization_mode="vector_entry_point",
        backend="torch",
        **contract_case(env_id)[0],
    )
    steps = venv.unwrapped.core.episode_steps
    venv.reset(seed=3)
    for _ in range(10):  # a start state the random excitation has moved
        venv.step(torch.zeros(venv.action_space.shape, dtype=torch.float64))
    x_start = venv.unwrapped.core.x.detach().clone()
    base_Ad = venv.unwrapped.model_parameters()[0]["Ad"].detach().clone()
    gen = torch.Generator().manual_seed(2)
    acts = torch.rand((steps,) + venv.action_space.shape, generator=gen, dtype=torch.float64)
    acts = acts * 1.6 - 0.8
    acts[1, 1, 0] = -1.3

    def loss(actions, x0, Ad):
        return _env_loss(venv, 3, actions, x0, Ad)

    _directional_check(loss, {"actions": acts, "x0": x_start, "Ad": base_Ad})


def test_no_in_place_errors_and_truncated_bptt():
    venv = gym.make_vec(
        "vibrogym/InvertedL-v1",
        4,
        vectorization_mode="vector_entry_point",
        backend="torch",
        scenario="payload_change_10g",
    )
    venv.reset(seed=0)
    params = venv.unwrapped.model_parameters(requires_grad=True)
    x0 = venv.unwrapped.core.x.detach().clone().requires_grad_(True)
    venv.unwrapped.set_state(x0)
    first = torch.full((4, 2), 0.3, dtype=torch.float64, requires_grad=True)
    loss = 0.0
    for k in range(150):  # across the payload change at 0.5 s = step 100
        _, r, *_ = venv.step(first if k == 0 else torch.zeros((4, 2)))
        loss = loss - r.sum()
    loss.backward()
    assert first.grad.abs().sum() > 0 and x0.grad.abs().sum() > 0
    assert params[0]["Ad"].grad.abs().sum() > 0 and params[0]["Bd"].grad.abs().sum() > 0
    g_first = first.grad.clone()
    venv.unwrapped.detach()  # truncated BPTT: the next segment starts a new graph
    second = torch.full((4, 2), 0.2, dtype=torch.float64, requires_grad=True)
    loss = 0.0
    for k in range(20):
        _, r, *_ = venv.step(second)
        loss = loss - r.sum()
    loss.backward()  # no "backward through the graph a second time"
    assert torch.equal(first.grad, g_first) and second.grad.abs().sum() > 0


def test_tip_mass_gradient_through_modes_and_zoh():
    """d(cost)/d(tip mass) through the differentiable modal model and ZOH
    (:func:`vibrogym.envs.torch_models.inverted_l_discrete`), torch env and functional API.

    Model: equal to the env's own (numpy: scipy's generalised eigh and expm) to 1e-6
    relative (measured 1.2e-7 at 12 g: the lowest eigenvalue of the stiffness matrix,
    condition number 3.7e9, is known to ~eps * cond in either computation). Gradient:
    central differences in the mass with a relative step 3e-4, tolerance 1e-4: measured
    differences to autograd 2.3e-3 / 2.0e-5 / 1.5e-5 / 2.3e-4 at steps 1e-2 / 1e-3 / 1e-4 /
    1e-5 (truncation ~h^2 above, the eigen-decomposition's rounding ~1e-9 / h below)."""
    from vibrogym.envs.torch_models import inverted_l_discrete

    venv = gym.make_vec(
        "vibrogym/InvertedL-v1",
        2,
        vectorization_mode="vector_entry_point",
        backend="torch",
        episode_length_s=0.3,
        scenario={
            "tip_mass": 0.012,
            "excitation": {"kind": "impulse", "time": 0.01, "amplitude": 0.001},
        },
    )
    venv.reset(seed=0)
    core = venv.unwrapped.core.host
    ref = core.discrete_matrices(int(core.model_id[0]))
    got = inverted_l_discrete(torch.tensor(0.012), venv)
    for key, value in ref.items():
        err = np.abs(got[key].numpy() - value).max() / max(np.abs(value).max(), 1e-300)
        assert err < 1e-6, (key, err)
    acts = torch.full((venv.unwrapped.core.episode_steps, 2, 2), 0.1, dtype=torch.float64)

    def cost(mass):
        venv.reset(seed=0)
        venv.unwrapped.model_parameters()[int(core.model_id[0])].update(
            inverted_l_discrete(mass, venv)
        )
        venv.unwrapped.detach()
        total = 0.0
        for a in acts:
            _, r, *_ = venv.step(a)
            total = total - r.sum()
        return total / core.dt

    mass = torch.tensor(0.012, dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(cost(mass), mass)
    h = 3e-4 * 0.012
    with torch.no_grad():
        fd = (cost(torch.tensor(0.012 + h)) - cost(torch.tensor(0.012 - h))) / (2 * h)
    assert grad != 0 and abs(float(grad) - float(fd)) <= 1e-4 * abs(float(fd))


def test_docs_example():
    """The "Gradients" example of docs/backends.md, run as written: the LQ cost of the
    optimised linear policy is at most half the open loop's (measured: 666 -> 134)."""
    import pathlib
    import re

    doc = (pathlib.Path(__file__).parents[1] / "docs" / "backends.md").read_text()
    section = doc[doc.index("## Gradients") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "docs/backends.md", "exec"), scope)
    costs = scope["costs"]
    assert len(costs) == 10 and costs[-1] < 0.5 * costs[0]


@pytest.mark.parametrize("env_id", LINEAR)
@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
@pytest.mark.parametrize("observation", ["sensors", "state"])
def test_backward_across_autoresets(env_id, mode, observation):
    """A policy's gradient through 2.5 episodes with autoresets (all copies at once: a new
    graph for the state, the old rewards keep theirs): finite and non-zero, no error. No
    scheduled excitation (20-step episodes): the policy's offset and the noise drive it."""
    dt = gym.make(env_id).unwrapped.dt
    venv = gym.make_vec(
        env_id,
        3,
        vectorization_mode="vector_entry_point",
        backend="torch",
        autoreset_mode=mode,
        episode_length_s=20 * dt,
        observation=observation,
        scenario={"excitation": []},
    )
    obs, _ = venv.reset(seed=0)
    m = venv.single_action_space.shape[0]
    K = torch.zeros(m, obs.shape[1], dtype=torch.float64, requires_grad=True)
    loss = 0.0
    for _ in range(50):  # 20 steps per episode
        obs, r, *_ = venv.step(obs.double() @ K.T + 0.1)
        loss = loss - r.sum()
    loss.backward()
    assert torch.isfinite(K.grad).all() and K.grad.abs().sum() > 0
