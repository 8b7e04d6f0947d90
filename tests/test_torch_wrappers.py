"""Gymnasium's stateful vector wrappers on the torch backend (:func:`numpy_wrapped`).

Independent computation: the same wrapper around the numpy vector env with the same seeds
and actions. Episode statistics and normalised rewards to 1e-9 relative (the torch and
numpy simulations agree to ~1e-14, ``tests/test_torch_backend.py``); normalised
observations to 1e-5 (float32 observations, normalised in float32 by the wrapper).
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers.vector import NormalizeObservation, NormalizeReward, RecordEpisodeStatistics

torch = pytest.importorskip("torch")

import vibrogym  # noqa: E402,F401  (registers the envs)
from catalog_cases import IDS, contract_case  # noqa: E402
from vibrogym.envs.torch_backend import numpy_wrapped  # noqa: E402


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(
    "wrapper", [RecordEpisodeStatistics, NormalizeObservation, NormalizeReward]
)
def test_numpy_wrappers_run_on_the_torch_backend(env_id, wrapper):
    """Every catalog env's torch vector env, its contract episode (which crosses an
    autoreset)."""
    kwargs, amp, steps = contract_case(env_id)
    kw = dict(kwargs, vectorization_mode="vector_entry_point")
    vn = wrapper(gym.make_vec(env_id, 3, **kw))
    vt = numpy_wrapped(gym.make_vec(env_id, 3, backend="torch", **kw), wrapper)
    on, _ = vn.reset(seed=2)
    ot, _ = vt.reset(seed=2)
    assert isinstance(ot, torch.Tensor)
    np.testing.assert_allclose(ot.numpy(), on, rtol=1e-5, atol=1e-6)
    acts = np.random.default_rng(0).uniform(-amp, amp, (steps, 3) + vn.single_action_space.shape)
    episodes = ends = 0
    for a in acts:
        on, rn, ten, trn, inn = vn.step(a)
        ot, rt, tet, trt, int_ = vt.step(torch.as_tensor(a))
        assert isinstance(ot, torch.Tensor) and isinstance(rt, torch.Tensor)
        np.testing.assert_allclose(ot.numpy(), on, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(rt.numpy(), rn, rtol=1e-9, atol=1e-9 * np.abs(rn).max())
        np.testing.assert_array_equal(tet.numpy(), ten)
        np.testing.assert_array_equal(trt.numpy(), trn)
        ends += bool(np.any(ten | trn))
        if "episode" in inn:
            episodes += 1
            for key in ("r", "l"):
                np.testing.assert_allclose(
                    int_["episode"][key].numpy(), inn["episode"][key], rtol=1e-9
                )
    if wrapper is RecordEpisodeStatistics:
        assert episodes == ends >= 1  # every step that ended an episode was recorded
