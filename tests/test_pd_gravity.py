"""``pd_gravity``: the rig's PD without the weight-current pre-compensation rests off
centre where its proportional current carries the weight; the rest position against an
independent static solution of the exact magnet force law."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import brentq

import vibrogym
from vibrogym import baselines
from vibrogym.plants.amb import AMBParams
from vibrogym.plants.amb.magnet import force_derivatives, pair_force
from vibrogym.plants.amb.rotor import rotor_matrices

KP = 2500.0  # A/m, the rig PD's proportional gain (DecentralizedPD default)


def _static_rest(p: AMBParams):
    """Bearing and sensor displacement (m) where the PD's static current ``-k_p y_s`` gives
    each vertical pair ``m g / 2`` (symmetric bearings, no tilt). The bearings carry the
    whole weight, so the static bending sag ``q_y = phi(z_b) m g / (m_b w_b^2)`` is the
    centred equilibrium's and the sensors read ``y_s = x + (phi(z_s) - phi(z_b)) q_y``."""
    phib, phis = p.mode_shape(p.bearing_position), p.mode_shape(p.sensor_position)
    qy = phib * p.rotor_mass * p.gravity / rotor_matrices(p).K[5, 5]

    def sensor(x):
        return x + (phis - phib) * qy

    def residual(x):
        return (
            pair_force(-KP * sensor(x), x, p.force_constant, p.bias_current, p.air_gap)
            - 0.5 * p.rotor_mass * p.gravity
        )

    x = brentq(residual, -p.touchdown_clearance, 0.0, xtol=1e-12)  # the root nearer the centre
    return x, sensor(x)


@pytest.mark.parametrize("internal", [True, False])
def test_pd_gravity_rests_off_centre_and_stable(internal):
    """1 s on ``levitate`` (seed 0): no touchdown; over the last 0.1 s the vertical sensor
    gaps sit at the static solution within 0.3 um (measured 0.03 um; the 0.2 um sensor noise
    through the loop gives a 0.15 um spread), 69 % of the clearance below the centre, the
    horizontal ones at the centre within 0.3 um; the spread is the noise's (< 0.5 um), not a
    limit cycle. The internal-PD-on env (PD cancelled) and the bare plant give the same."""
    p = AMBParams()
    x_b, y_s = _static_rest(p)
    assert -0.75 * p.touchdown_clearance < x_b < -0.6 * p.touchdown_clearance
    # statically stable there: the PD's stiffness beats the magnets' negative one
    di, dx = force_derivatives(-KP * y_s, x_b, p.force_constant, p.bias_current, p.air_gap)
    assert KP * di - dx > 0.5 * (KP * p.current_gain - p.position_stiffness)

    env = gym.make("vibrogym/AMBSpindle-v1", scenario="levitate", internal_controller=internal)
    ep = vibrogym.rollout(env, baselines.make("pd_gravity", env), seed=0)
    assert not ep.terminated and ep.lengths == 2500
    g = ep.infos["gap_true"][-250:]
    np.testing.assert_allclose(g[:, 2:].mean(0), [y_s, y_s], atol=0.3e-6)
    np.testing.assert_allclose(g[:, :2].mean(0), [0.0, 0.0], atol=0.3e-6)
    assert g.std(0).max() < 0.5e-6
    assert np.abs(ep.infos["gap_true"][:, 2:]).max() < 0.75 * p.touchdown_clearance


def test_pd_gravity_without_release_drops_to_touchdown():
    """``release_s=None``: the weight current goes in one sample, a 3.7 N step per bearing
    from the centred start; the PD's overshoot reaches the backup bearing (documented
    reason for the default release)."""
    env = gym.make("vibrogym/AMBSpindle-v1", scenario="levitate")
    ep = vibrogym.rollout(env, baselines.make("pd_gravity", env, release_s=None), seed=0)
    assert ep.terminated and ep.lengths < 100


def test_command_offset_release_is_exponential_and_per_copy():
    """The subtracted share after ``k`` steps is ``1 - exp(-k / release_steps)`` for each
    copy, restarting with a masked reset."""
    from vibrogym.baselines.amb import CommandOffset
    from vibrogym.baselines.base import BaseController

    class Zero(BaseController):
        supports_batch = True

        def reset(self, seed=None, mask=None):
            pass

        def act(self, observation):
            return np.zeros(np.shape(observation))

    c = CommandOffset(Zero((4,)), [0.0, 0.0, 0.2, 0.2], 0.5, release_steps=10.0)
    c.reset()
    outs = [c.act(np.zeros((2, 4))) for _ in range(5)]
    c.reset(mask=np.array([True, False]))
    after = c.act(np.zeros((2, 4)))
    share = -np.expm1(-np.arange(5) / 10.0)
    np.testing.assert_allclose([o[0, 2] for o in outs], -0.4 * share, rtol=1e-12)
    np.testing.assert_allclose(after[:, 2], [0.0, -0.4 * -np.expm1(-0.5)], rtol=1e-12)
