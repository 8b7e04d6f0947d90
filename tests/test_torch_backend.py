"""The torch backend of every registered env (CPU) against the numpy vector env.

The envs come from :mod:`vibrogym.envs.catalog`, their episodes from each env's
``CONTRACT_CASE`` (``tests/catalog_cases.py``): every linear env through
:class:`~vibrogym.envs.torch_backend.TorchVectorEnv`, and every env, the nonlinear AMB
included, through ``gym.make_vec(..., backend="torch")``, which gives each env its torch
vector env (today the AMB's :class:`~vibrogym.envs.amb_torch.AMBTorchVectorEnv`, chosen in
:func:`vibrogym.envs.make_vector_env`).

Independent computation: the numpy vector env with the same seeds and actions. float64:
states, noise-free outputs, inputs, forces and rewards to 1e-9 relative (measured: 3e-15;
the products are summed in another order), the float32 observations to 1e-6 relative (one
float32 rounding of the same float64 sum; measured: identical). float32 (torch and numpy
both with ``dtype="float32"``): 1e-5 relative on everything (measured: identical observations
and states, returns within 2e-9, the rewards being float32 dot products summed in another
order).
"""

import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

torch = pytest.importorskip("torch")

import vibrogym  # noqa: E402,F401  (registers the envs)
from catalog_cases import IDS, LINEAR, contract_case  # noqa: E402
from vibrogym.envs import catalog  # noqa: E402
from vibrogym.envs.torch_backend import TorchVectorEnv  # noqa: E402
from vibrogym.errors import ActionError, ParameterError  # noqa: E402


def _case(env_id):
    """The env's contract case with the state in ``info`` (compared too)."""
    kwargs, amp, steps = contract_case(env_id)
    return {**kwargs, "expose_state": True}, amp, steps


def _make(env_id, num_envs, backend, mode, **extra):
    kw = dict(_case(env_id)[0], **extra)
    return gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        backend=backend,
        **kw,
    )


def _np(x):
    return x.cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def _compare(a, b, rtol, what):
    a, b = _np(a).astype(float), _np(b).astype(float)
    assert a.shape == b.shape, what
    np.testing.assert_allclose(
        a, b, rtol=rtol, atol=rtol * max(np.abs(b).max(), 1e-300), err_msg=what
    )


def _side_by_side(env_id, num_envs, mode, obs_rtol, rtol, dtype="float64", reset_at=None):
    _, amp, steps = _case(env_id)
    vn = _make(env_id, num_envs, "numpy", mode, dtype=dtype)
    vt = _make(env_id, num_envs, "torch", mode, dtype=dtype, device="cpu")
    acts = np.random.default_rng(3).uniform(
        -amp, amp, (steps, num_envs) + vn.single_action_space.shape
    )
    acts = acts.astype(np.float32)  # what a policy gives; both envs get the same numbers
    on, inn = vn.reset(seed=11)
    ot, int_ = vt.reset(seed=11)
    _compare(ot, on, obs_rtol, "reset obs")
    n_final = 0
    for k, a in enumerate(acts):
        if reset_at is not None and k == reset_at:  # a partial reset: copies drift apart
            mask = np.arange(num_envs) % 2 == 0
            on, _ = vn.reset(options={"reset_mask": mask})
            ot, _ = vt.reset(options={"reset_mask": torch.as_tensor(mask)})
            _compare(ot, on, obs_rtol, "partial reset obs")
        on, rn, ten, trn, inn = vn.step(a)
        ot, rt, tet, trt, int_ = vt.step(torch.as_tensor(a, dtype=torch.float32))
        assert isinstance(ot, torch.Tensor) and ot.dtype == torch.float32
        assert rt.dtype == vt.unwrapped.dtype and trt.dtype == torch.bool
        _compare(ot, on, obs_rtol, f"obs step {k}")
        _compare(rt, rn, rtol, f"reward step {k}")
        np.testing.assert_array_equal(_np(tet), ten)
        np.testing.assert_array_equal(_np(trt), trn)
        assert set(int_) == set(inn)
        for key in inn:
            if key == "final_info":
                assert set(int_[key]) == set(inn[key])
            elif key == "final_obs":
                _compare(int_[key], inn[key], obs_rtol, f"final_obs step {k}")
                n_final += 1
            elif key.startswith("_") or key == "saturated":
                np.testing.assert_array_equal(_np(int_[key]), inn[key], err_msg=key)
            else:
                _compare(int_[key], inn[key], rtol, f"{key} step {k}")
    return n_final


@pytest.mark.parametrize("env_id", LINEAR)
@pytest.mark.parametrize("num_envs", [1, 4])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_float64_matches_numpy_vector_env(env_id, num_envs, mode):
    """The contract case's random excitation and events (the inverted-L's payload change),
    saturated actions and its autoresets; SAME_STEP also compares ``final_obs``."""
    n_final = _side_by_side(env_id, num_envs, mode, obs_rtol=1e-6, rtol=1e-9)
    assert (n_final >= 1) == (mode == AutoresetMode.SAME_STEP)


@pytest.mark.parametrize("env_id", LINEAR)
def test_partial_resets_and_model_groups(env_id):
    """DISABLED mode with a partial reset after 60 steps (after the inverted-L's payload
    change: its copies then run different models, the grouped product) and noise read at
    different positions."""
    _side_by_side(env_id, 3, AutoresetMode.DISABLED, obs_rtol=1e-6, rtol=1e-9, reset_at=60)


@pytest.mark.parametrize("env_id", LINEAR)
def test_float32_matches_numpy_float32(env_id):
    _side_by_side(env_id, 3, AutoresetMode.NEXT_STEP, obs_rtol=1e-5, rtol=1e-5, dtype="float32")


@pytest.mark.parametrize("env_id", IDS)
def test_every_env_has_a_torch_vector_env_equal_to_numpy_and_differentiable(env_id):
    """``gym.make_vec(id, backend="torch")`` of every catalog env (a linear one is a
    :class:`TorchVectorEnv`, a nonlinear one its own subclass of it): the contract case's episode through its NEXT_STEP autoresets
    gives the numpy vector env's terminations and truncations, its rewards to 1e-9
    relative and its observations to 1e-6 (one float32 rounding on the numpy side), and
    the rewards of the first 20 steps carry gradients to the actions (float64, CPU)."""
    kwargs, amp, steps = contract_case(env_id)
    kw = dict(kwargs, vectorization_mode="vector_entry_point")
    vn = gym.make_vec(env_id, 3, **kw)
    vt = gym.make_vec(env_id, 3, backend="torch", **kw)
    assert isinstance(vt.unwrapped, TorchVectorEnv)  # a nonlinear env: its own subclass
    assert (type(vt.unwrapped) is TorchVectorEnv) == catalog.entry(env_id).linear
    acts = np.random.default_rng(7).uniform(-amp, amp, (steps, 3) + vn.single_action_space.shape)
    _compare(vt.reset(seed=13)[0], vn.reset(seed=13)[0], 1e-6, "reset obs")
    leaves, loss = [], 0.0
    for k, a in enumerate(acts):
        at = torch.tensor(a, requires_grad=True)
        on, rn, ten, trn, _ = vn.step(a)
        ot, rt, tet, trt, _ = vt.step(at)
        _compare(ot.detach(), on, 1e-6, f"obs step {k}")
        _compare(rt.detach(), rn, 1e-9, f"reward step {k}")
        np.testing.assert_array_equal(_np(tet), ten)
        np.testing.assert_array_equal(_np(trt), trn)
        if k < 20:
            leaves.append(at)
            loss = loss - rt.sum()
    loss.backward()
    assert sum(float(a.grad.abs().sum()) for a in leaves) > 0


def test_copy_i_is_the_single_env_seeded_seed_plus_i():
    env_id = "vibrogym/InvertedL-v1"
    vt = TorchVectorEnv(env_id, 3, episode_length_s=0.2, scenario="random")
    obs = [vt.reset(seed=20)[0][2].numpy()]
    single = gym.make(env_id, episode_length_s=0.2, scenario="random")
    ref = [single.reset(seed=22)[0]]
    for k in range(30):
        a = np.full((3, 2), 0.1 * (k % 5))
        obs.append(vt.step(torch.as_tensor(a))[0][2].numpy())
        ref.append(single.step(a[2])[0])
    np.testing.assert_allclose(np.array(obs), np.array(ref), rtol=1e-6, atol=1e-9)


def test_api_spaces_saturation_and_infos():
    venv = gym.make_vec(
        "vibrogym/ViscoelasticBeam-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        backend="torch",
    )
    env = venv.unwrapped
    assert isinstance(env, TorchVectorEnv) and env.device == torch.device("cpu")
    assert env.observation_space.shape == (2, 1)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = venv.reset(seed=0)
    assert obs.shape == (2, 1) and info["_saturated"].dtype == torch.bool
    _, r, term, trunc, info = venv.step(torch.tensor([[2.0], [0.5]]))
    assert r.shape == (2,) and r.dtype == torch.float64 and term.shape == trunc.shape == (2,)
    np.testing.assert_array_equal(info["saturated"].numpy(), [[True], [False]])
    assert info["voltage"][0].item() == pytest.approx(100.0)  # saturated at the amplifier (+-100 V)
    assert {"time", "excitation_force", "voltage", "strain_true"} <= set(info)
    with pytest.raises(ActionError, match="NaN"):
        venv.step(torch.tensor([[float("nan")], [0.0]]))
    with pytest.raises(ActionError, match="shape"):
        venv.step(torch.zeros(3, 1))
    o1 = venv.step(torch.zeros(2, 1))[0]
    o2 = venv.step(torch.zeros(2, 1))[0]
    assert o1.data_ptr() != o2.data_ptr()  # observations do not share memory
    with pytest.warns(UserWarning, match="render_mode"):
        assert venv.render() is None
    frames = TorchVectorEnv("vibrogym/InvertedL-v1", 1, render_mode="rgb_array")
    frames.reset(seed=0)
    frames.step(torch.full((1, 2), 0.5))
    assert frames.render()[0].std() > 0


def test_bad_backend_device_dtype_and_amb_rejected():
    kw = {"num_envs": 2, "vectorization_mode": "vector_entry_point"}
    with pytest.raises(ParameterError, match=r"backend = 'jax' is not one of \['numpy', 'torch'\]"):
        gym.make_vec("vibrogym/InvertedL-v1", backend="jax", **kw)
    with pytest.raises(ParameterError, match="device = 'cpu' needs backend='torch'"):
        gym.make_vec("vibrogym/InvertedL-v1", device="cpu", **kw)
    with pytest.raises(ParameterError, match="device = 'tpu7' is not a torch device"):
        gym.make_vec("vibrogym/InvertedL-v1", backend="torch", device="tpu7", **kw)
    if not torch.cuda.is_available():
        with pytest.raises(ParameterError, match="device = 'cuda' is not available"):
            TorchVectorEnv("vibrogym/InvertedL-v1", 2, device="cuda")
    with pytest.raises(ParameterError, match="dtype"):
        TorchVectorEnv("vibrogym/InvertedL-v1", 2, dtype=torch.float16)
    for env_id in catalog.env_ids(linear=False):  # each has its own (make_vec dispatches)
        with pytest.raises(ParameterError, match="only the linear envs"):
            TorchVectorEnv(env_id, 2)
    with pytest.raises(ParameterError, match="env_id"):
        TorchVectorEnv("vibrogym/NoSuch-v0", 2)
    env = TorchVectorEnv("vibrogym/InvertedL-v1", 2, dtype="float32")
    assert env.dtype == torch.float32 and env.core.host.dtype == np.float32


def test_without_torch_numpy_works_and_torch_backend_says_why(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # as if torch were not installed
    monkeypatch.delitem(sys.modules, "vibrogym.envs.torch_backend")
    kw = {"num_envs": 2, "vectorization_mode": "vector_entry_point"}
    venv = gym.make_vec("vibrogym/InvertedL-v1", **kw)
    venv.reset(seed=0)
    assert isinstance(venv.step(np.zeros((2, 2)))[0], np.ndarray)
    with pytest.raises(ModuleNotFoundError, match="backend='torch' needs PyTorch"):
        gym.make_vec("vibrogym/InvertedL-v1", backend="torch", **kw)


def test_float32_actions_are_checked_in_float64_like_numpy():
    """The range check sees the action as given (float64), not rounded to the env's float32:
    1 + 1e-8 is flagged as saturated and 1e39 clipped (not taken for inf), as in numpy."""
    acts = np.array([[1.0 + 1e-8, 0.5], [1e39, -1e39]])
    flags = {}
    for backend in ("numpy", "torch"):
        env = gym.make_vec(
            "vibrogym/InvertedL-v1",
            num_envs=2,
            vectorization_mode="vector_entry_point",
            backend=backend,
            dtype="float32",
        )
        env.reset(seed=0)
        _, _, _, _, info = env.step(acts)
        flags[backend] = _np(info["saturated"])
        np.testing.assert_allclose(
            _np(info["voltage"]), [[220.0, 110.0], [220.0, -220.0]], rtol=1e-6
        )
    np.testing.assert_array_equal(flags["torch"], flags["numpy"])
    assert flags["torch"].tolist() == [[True, False], [True, True]]
