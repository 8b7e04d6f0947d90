"""Gymnasium's stateful vector wrappers on the torch backend (:func:`numpy_wrapped`).

Independent computation: the same wrapper around the numpy vector env with the same seeds
and actions. Episode statistics and normalised rewards to 1e-9 relative (the torch and
numpy simulations agree to ~1e-14, ``tests/test_torch_backend.py``); normalised
observations to 1e-5 (float32 observations, normalised in float32 by the wrapper).
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers.vector import (NormalizeObservation, NormalizeReward,
                                       RecordEpisodeStatistics)

torch = pytest.importorskip("torch")

import vibrogym  # noqa: E402,F401  (registers the envs)
from vibrogym.envs.torch_backend import numpy_wrapped  # noqa: E402

KW = dict(vectorization_mode="vector_entry_point", episode_length_s=0.2, scenario="random")


@pytest.mark.parametrize("wrapper", [RecordEpisodeStatistics, NormalizeObservation,
                                     NormalizeReward])
def test_numpy_wrappers_run_on_the_torch_backend(wrapper):
    vn = wrapper(gym.make_vec("vibrogym/InvertedL-v1", 3, **KW))
    vt = numpy_wrapped(gym.make_vec("vibrogym/InvertedL-v1", 3, backend="torch", **KW), wrapper)
    on, _ = vn.reset(seed=2)
    ot, _ = vt.reset(seed=2)
    assert isinstance(ot, torch.Tensor)
    np.testing.assert_allclose(ot.numpy(), on, rtol=1e-5, atol=1e-6)
    acts = np.random.default_rng(0).uniform(-1, 1, (95, 3, 2))  # past one episode (40 steps)
    episodes = 0
    for a in acts:
        on, rn, ten, trn, inn = vn.step(a)
        ot, rt, tet, trt, int_ = vt.step(torch.as_tensor(a))
        assert isinstance(ot, torch.Tensor) and isinstance(rt, torch.Tensor)
        np.testing.assert_allclose(ot.numpy(), on, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(rt.numpy(), rn, rtol=1e-9, atol=1e-9 * np.abs(rn).max())
        np.testing.assert_array_equal(trt.numpy(), trn)
        if "episode" in inn:
            episodes += 1
            for key in ("r", "l"):
                np.testing.assert_allclose(int_["episode"][key].numpy(), inn["episode"][key],
                                           rtol=1e-9)
    if wrapper is RecordEpisodeStatistics:
        assert episodes == 2  # both episode ends of the 95 steps were recorded
