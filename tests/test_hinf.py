"""Tests of the mixed-sensitivity H-infinity design and LinearController (vibrogym.baselines.hinf)."""

import control
import numpy as np
import pytest

from vibrogym.baselines.hinf import (
    LinearController,
    additive_error,
    diagonal_weight,
    first_order_weight,
    mixed_sensitivity,
    performance_weight,
)
from vibrogym.errors import ParameterError, ShapeError
from vibrogym.plants.linear import LinearModel


def levitated_pair(k=100.0, kc=30.0, gain=1.0):
    """Two unit masses with negative stiffness k (N/m, destabilising) coupled by kc:
    a rigid rotor on two bearings in miniature. Open-loop poles +-sqrt(k), +-sqrt(k - 2 kc)."""
    Kn = np.array([[k - kc, kc], [kc, k - kc]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [Kn, np.zeros((2, 2))]])
    B = np.vstack([np.zeros((2, 2)), gain * np.eye(2)])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    return LinearModel(A, B, C)


def _freq(sys, omega):
    """Frequency response (k, p, m) from the state-space matrices, computed here by hand."""
    A, B, C, D = (np.asarray(x) for x in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    return np.stack([C @ np.linalg.solve(1j * w * eye - A, B) + D for w in omega])


@pytest.fixture(scope="module")
def design():
    model = levitated_pair()
    Wp = performance_weight(2.0, 2.0, 1e-3)
    Wu = first_order_weight(1e-4, 0.1, 300.0)
    return model, mixed_sensitivity(model, Wp, Wu)


def test_open_loop_unstable_closed_loop_stable(design):
    model, d = design
    assert np.max(model.poles().real) == pytest.approx(10.0)
    G, K = model.to_control(inputs="u"), d.K
    Acl = np.block([[G.A - G.B @ K.D @ G.C, -G.B @ K.C], [K.B @ G.C, K.A]])
    assert np.max(np.linalg.eigvals(Acl).real) < -1e-6
    assert 1.0 < d.gamma < 10.0


def test_weighted_norms_bounded_by_gamma_on_a_grid(design):
    """||W_p S||, ||W_u K S|| <= gamma, and the stacked norm reaches gamma (to 2 %), by
    frequency gridding (2000 log-spaced points, 1e-3..1e5 rad/s), independently of mixsyn."""
    model, d = design
    omega = np.logspace(-3, 5, 2000)
    G = model.frequency_response(omega)
    Kf = _freq(d.K, omega)
    Wp, Wu = _freq(d.Wp, omega), _freq(d.Wu, omega)
    S = np.linalg.inv(np.eye(2)[None] + G @ Kf)
    top, bottom = Wp @ S, Wu @ Kf @ S
    sv = lambda X: np.linalg.svd(X, compute_uv=False)[:, 0]  # noqa: E731
    assert sv(top).max() <= d.gamma * (1 + 1e-6)
    assert sv(bottom).max() <= d.gamma * (1 + 1e-6)
    stacked = sv(np.concatenate([top, bottom], axis=1)).max()
    assert stacked <= d.gamma * (1 + 1e-6)
    assert stacked >= 0.98 * d.gamma


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_discrete_controller_stabilizes_sampled_plant(design, method):
    model, d = design
    dt = 1 / 2500  # the paper's 2.5 kHz
    Kd = d.discretize(dt, method=method)
    assert Kd.dt == dt
    dm = model.discretize(dt)
    plant = control.ss(dm.Ad, dm.Bd, dm.C, dm.D, dt)
    cl = control.feedback(plant, Kd, sign=+1)
    assert np.max(np.abs(cl.poles())) < 1.0


def test_fast_controller_pole_is_residualized(design):
    """The synthesis leaves one pole far above Nyquist; discretize() removes it, and the
    discrete response matches the continuous -K(jw) up to a tenth of Nyquist within 1 %
    (Tustin's frequency warping there is (w dt / 2)^2 / 3 ~ 8e-4)."""
    _, d = design
    dt = 1 / 2500
    assert np.max(np.abs(d.K.poles())) > 100 / dt
    Kd = d.discretize(dt)
    assert Kd.nstates == d.K.nstates - 1
    omega = np.logspace(-1, np.log10(0.1 * np.pi / dt), 60)
    cont = -_freq(d.K, omega)
    disc = np.stack([np.asarray(Kd(np.exp(1j * w * dt))) for w in omega])
    err = np.abs(disc - cont).max(axis=(1, 2)) / np.abs(cont).max(axis=(1, 2))
    assert err.max() < 0.01


def test_linear_controller_runs_the_discrete_system_and_clips(design):
    _, d = design
    Kd = d.discretize(1 / 2500)
    rng = np.random.default_rng(0)
    ys = 1e-3 * rng.standard_normal((200, 2))
    resp = control.forced_response(Kd, U=ys.T)
    ctrl = LinearController(Kd, action_scale=1e6)
    acts = np.array([ctrl.act(y) for y in ys]) * 1e6
    np.testing.assert_allclose(acts, resp.outputs.T, rtol=1e-9, atol=1e-12)
    small = LinearController(Kd, action_scale=1e-6)
    a = small.act(np.array([1.0, -1.0]))
    assert np.all(np.abs(a) == 1.0) and small.episode_info()["saturated_steps"] == 1
    # observation selection
    sel = LinearController(Kd, action_scale=1e6, observation_index=[2, 0])
    np.testing.assert_allclose(sel.act(np.array([ys[0, 1], 9.0, ys[0, 0]])) * 1e6, acts[0])


def test_additive_error_of_neglected_flexible_mode():
    """Rigid model vs rigid + one flexible mode: the additive error is the flexible mode's own
    response, |b c / (w_f^2 - w^2 + 2 j zeta w_f w)|, checked at three frequencies."""
    rigid = LinearModel([[0.0, 1.0], [100.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    wf, zf = 500.0, 0.01
    full = LinearModel(
        [[0, 1, 0, 0], [100, 0, 0, 0], [0, 0, 0, 1], [0, 0, -(wf**2), -2 * zf * wf]],
        [[0], [1], [0], [0.3]],
        [[1, 0, 0.5, 0]],
    )
    omega = np.array([10.0, 500.0, 2000.0])
    expected = np.abs(0.15 / (wf**2 - omega**2 + 2j * zf * wf * omega))
    np.testing.assert_allclose(additive_error(full, rigid, omega), expected, rtol=1e-9)
    np.testing.assert_allclose(
        additive_error(full.to_control("u"), rigid.to_control("u"), omega), expected, rtol=1e-9
    )


def test_weights_and_errors():
    w = first_order_weight(0.01, 2.0, 100.0)
    assert abs(w(0j)) == pytest.approx(0.01) and abs(w(1e7j)) == pytest.approx(2.0, rel=1e-4)
    wp = performance_weight(2.0, 10.0, 1e-3)
    assert abs(wp(0j)) == pytest.approx(1e3) and abs(wp(1e8j)) == pytest.approx(0.5, rel=1e-4)
    with pytest.raises(ParameterError, match="max_sensitivity"):
        performance_weight(0.5, 10.0)
    with pytest.raises(ParameterError, match="corner_rad_s"):
        first_order_weight(0.01, 1.0, -1.0)
    with pytest.raises(ParameterError, match="discrete"):
        LinearController(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
    Kd = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    with pytest.raises(ShapeError):
        LinearController(Kd).act(np.zeros(2))
    with pytest.raises(ShapeError, match="Wp"):
        mixed_sensitivity(
            levitated_pair(), diagonal_weight(wp, 3), first_order_weight(1e-4, 0.1, 300.0)
        )
