"""The equal-prior selection of ``lqg_robust`` (and ``mpc_robust``) over a payload prior that
is one interval or a union of intervals (the tasks' priors; the grids of
vibrogym.baselines.prior_grid, shared with the AMB's ``robust_unbalance``)."""

import gymnasium as gym
import numpy as np
import pytest

from vibrogym import baselines
from vibrogym.baselines.prior_grid import as_intervals, union_grid
from vibrogym.errors import ParameterError

IL = "vibrogym/InvertedL-v1"
UNION = [[0.002, 0.008], [0.012, 0.020]]


def test_one_interval_grid_is_the_linspace_of_before():
    """Unchanged behaviour for a single interval: the very same points, bit for bit."""
    np.testing.assert_array_equal(
        union_grid("n", [(0.002, 0.020)], 19), np.linspace(0.002, 0.020, 19)
    )


def test_union_grid_shares_points_by_length_and_keeps_every_end():
    """Lengths 6 and 8 g, 10 points: 2 ends each plus 6 shared 6:8 (2.57 and 3.43, the
    larger remainder rounds up): 5 and 5."""
    pts = union_grid("n", [(0.002, 0.008), (0.012, 0.020)], 10)
    np.testing.assert_allclose(
        pts, np.r_[np.linspace(0.002, 0.008, 5), np.linspace(0.012, 0.020, 5)], rtol=0, atol=0
    )
    pts = union_grid("n", [(0.002, 0.008), (0.012, 0.020)], 19)  # 8.14 and 10.86 -> 8 and 11
    assert pts.size == 19 and np.sum(pts <= 0.008) == 8
    assert {0.002, 0.008, 0.012, 0.020} <= set(pts.tolist())
    with pytest.raises(ParameterError, match=r"n = 3 is outside the allowed range \[4, 100\]"):
        union_grid("n", [(0.002, 0.008), (0.012, 0.020)], 3)


@pytest.mark.parametrize(
    "value,expected",
    [
        ([0.002, 0.02], [(0.002, 0.02)]),
        ((0.002, 0.02), [(0.002, 0.02)]),
        (UNION, [(0.002, 0.008), (0.012, 0.020)]),
        (np.array(UNION), [(0.002, 0.008), (0.012, 0.020)]),
    ],
)
def test_payload_intervals_accepts_an_interval_or_a_union(value, expected):
    assert as_intervals("r", value, 0.002, 0.020, "kg") == expected


@pytest.mark.parametrize(
    "value,match",
    [
        ([0.001, 0.02], r"r\[0\] = 0.001 kg is outside the allowed range \[0.002, 0.02\] kg"),
        ([[0.002, 0.008], [0.012, 0.03]], r"r\[1\]\[1\] = 0.03 kg is outside the allowed range"),
        ([0.02, 0.002], "each interval must be increasing"),
        ([[0.002, 0.010], [0.008, 0.02]], "intervals disjoint, in increasing order"),
        ([[0.012, 0.02], [0.002, 0.008]], "intervals disjoint, in increasing order"),
        ([0.002], r"must be \[low, high\] or a union of intervals"),
        (0.01, r"must be \[low, high\] or a union of intervals"),
        ([0.002, [0.01, 0.02]], "must be a number"),
    ],
)
def test_payload_interval_errors_name_the_entry_and_the_range(value, match):
    with pytest.raises(ParameterError, match=match):
        as_intervals("r", value, 0.002, 0.020, "kg")


def test_lqg_robust_selects_inside_a_union_prior():
    """With the union prior every candidate and evaluation payload lies in the union (none
    in the 8-12 g gap), and the chosen design is one of them."""
    env = gym.make(IL)
    prior = {"design_model": {"tip_mass": 0.002}, "parameters": {"tip_mass": UNION}}
    ctrl = baselines.make("lqg_robust", env, prior=prior, n_candidates=6, n_grid=4)
    masses = [c["model"]["tip_mass"] for c in ctrl.candidates]
    assert len(masses) == 6 and not any(0.008 < m < 0.012 for m in masses)
    assert ctrl.cost_ratios.shape == (6, 4) and ctrl.design_tip_mass in masses


def test_lqg_robust_takes_the_tuning_knobs():
    """``control_weight_scale`` and ``sensor_std`` reach the candidates (the knobs the tasks'
    tuning grids turn): the reward's own R (1/32 of the design weight) gives larger gains."""
    env = gym.make(IL)
    prior = {"design_model": {"tip_mass": 0.002}, "parameters": {"tip_mass": UNION}}
    kw = dict(prior=prior, n_candidates=4, n_grid=4)
    base = baselines.make("lqg_robust", env, **kw)
    light = baselines.make("lqg_robust", env, control_weight_scale=1 / 32, sensor_std=0.3, **kw)
    assert np.abs(light.inner.K).max() > 2 * np.abs(base.inner.K).max()
    assert light.design["sensor_std"] == 0.3
    with pytest.raises(ParameterError, match=r"control_weight_scale = 0 is outside"):
        baselines.make("lqg_robust", env, control_weight_scale=0, **kw)


def test_lqg_robust_names_an_env_without_a_design_prior():
    """The design prior is part of the design interface: an env that publishes none (the
    AMB, whose equal-prior design is robust_unbalance) is refused by name, not guessed."""
    from vibrogym.baselines.robust import lqg_robust

    env = gym.make("vibrogym/AMBSpindle-v1").unwrapped
    assert env.design_prior() is None
    with pytest.raises(ParameterError, match=r"'vibrogym/AMBSpindle-v1' publishes no design prior"):
        lqg_robust(env)


def test_lqg_robust_beam_grid_options_need_ranges():
    env = gym.make("vibrogym/ViscoelasticBeam-v1").unwrapped
    assert env.design_prior().models == ("method1", "method2", "subspace")
    with pytest.raises(ParameterError, match=r"n_candidates and n_grid need a prior with ranges"):
        baselines.make("lqg_robust", env, n_grid=3)
