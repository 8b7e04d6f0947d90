"""Tests of the LVQ classification switching baseline (offline table, classifier, online)."""

import control
import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401
from vibrogym.baselines.lvq_switching import (
    LVQSwitchingController,
    TableConfig,
    antialias_filter,
    build_table,
    closed_loop_poles,
    design_class,
    member_models,
)
from vibrogym.baselines.pole_region import PoleRegion
from vibrogym.baselines.lqg import ObserverController
from vibrogym.commands.payload_experiment import reduced_grid
from vibrogym.identification.lvq import LVQ1, competitive_clustering
from vibrogym.identification.spectral import apparent_frequency
from vibrogym.plants import inverted_l as plant

CFG = TableConfig(grid=tuple(reduced_grid()))


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return build_table(CFG, cache=tmp_path_factory.mktemp("cache"))


def _sim(v, h, m, cfg=CFG):
    p = plant.InvertedLParams(vertical_length=v, horizontal_length=h, tip_mass=m)
    return plant.linear_model(
        p, cfg.check_modes, static_correction=True, antialias=antialias_filter(cfg)
    ).discretize(cfg.dt)


def _damp_decay(loop):
    """Slowest decay rate (1/s) of a discrete python-control system, from control.damp
    (wn = |ln z| / dt, zeta = -Re(ln z) / |ln z|): decay = zeta wn; independent of
    vibrogym.baselines.pole_region."""
    wn, zeta, _ = control.damp(loop, doprint=False)
    return float(np.min(zeta * wn))


def test_every_grid_member_is_in_the_region_with_its_class_controller(table):
    """Each member's own 6-mode simulation model in feedback with its class LQG: the poles of
    python-control's interconnection (independent of closed_loop_matrix) decay at least as
    fast as the region demands (tolerance 1e-6 1/s: the two eigenvalue routes agree to
    ~1e-10 in |z|, i.e. 2e-8 1/s at dt = 5 ms), and the stored radius and decay match."""
    assert table.n_classes >= 2
    for i, (v, h, m) in enumerate(CFG.grid):
        c = int(table.member_labels[i])
        sim = _sim(v, h, m)
        ctrl = ObserverController(*table.gains(c), action_scale=220.0)
        P = control.ss(sim.Ad, sim.Bd, sim.C, sim.D, CFG.dt)
        loop = control.feedback(P, ctrl.as_statespace(dt=CFG.dt), sign=+1)
        radius = np.abs(control.poles(loop)).max()
        decay = _damp_decay(loop)
        assert decay >= table.region[0] - 1e-6
        assert radius == pytest.approx(table.member_radius[i], abs=1e-8)
        assert decay == pytest.approx(table.member_decay[i], abs=1e-6)


def test_region_is_the_nominal_designs_own_and_binds(table):
    """The default region is the decay rate of the nominal 2 g design on its own plant
    (python-control: control.damp of its closed loop); it binds: the 2-20 g grid gets
    several distinct class weights, and each class's weight is the largest of its ladder
    (one step up puts some member outside the region)."""
    _, f, sim, design = member_models(CFG, *CFG.nominal)
    nominal = design_class(CFG, design, f, CFG.rho0)
    P = control.ss(sim.Ad, sim.Bd, sim.C, sim.D, CFG.dt)
    loop = control.feedback(P, nominal.as_statespace(dt=CFG.dt), sign=+1)
    assert table.region[0] == pytest.approx(_damp_decay(loop), rel=1e-7)
    assert 5.0 < table.region[0] < 10.0  # measured 7.71 1/s: the first mode, zeta 0.045
    assert table.region[1] == 0.0
    assert len(np.unique(np.round(table.rho, 9))) >= 2
    heavy = table.member_labels[CFG.grid.index((0.1, 0.1, 0.020))]
    light = table.member_labels[CFG.grid.index((0.1, 0.1, 0.002))]
    assert table.rho[heavy] < table.rho[light]  # a slower class needs more control
    region = PoleRegion(*table.region)
    data = [member_models(CFG, *g) for g in CFG.grid]
    sims = [d[2] for d in data]
    true_f = np.array([d[1] for d in data])
    for c in range(table.n_classes):
        members = np.flatnonzero(table.member_labels == c)
        # the class model's shapes: the member nearest the class's true centre frequencies
        medoid = members[np.argmin(((true_f[members] - table.class_freqs[c]) ** 2).sum(axis=1))]
        mine = design_class(CFG, data[medoid][3], table.class_freqs[c], table.rho[c])
        np.testing.assert_allclose(mine.K, table.K[c], rtol=1e-9)  # the table's own design
        up = design_class(CFG, data[medoid][3], table.class_freqs[c], table.rho[c] * CFG.rho_factor)
        poles = closed_loop_poles(up, sims, members)
        assert not all(region.contains(z, CFG.dt) for z in poles)


def test_without_reweighting_every_class_keeps_rho0(tmp_path):
    grid = tuple(g for g in CFG.grid if g[:2] == (0.1, 0.1))
    t = build_table(TableConfig(grid=grid, reweight=False), cache=tmp_path)
    np.testing.assert_array_equal(t.rho, np.full(t.n_classes, 1.0))
    assert t.member_decay.min() < t.region[0]  # ... and then heavy members are slower


def test_lvq_classifies_payloads_between_grid_points(table):
    """Payloads 3, 5, ..., 19 g (off the 2 g grid): the LVQ class is that of a neighbouring
    grid payload in >= 90 % of cases, and its controller stabilises the off-grid plant."""
    lab = {g: int(c) for g, c in zip(CFG.grid, table.member_labels)}
    hits, total = 0, 0
    for v, h in {(g[0], g[1]) for g in CFG.grid}:
        for mg in range(3, 20, 2):
            m = mg / 1000
            f = apparent_frequency(plant.natural_frequencies(v, h, m, 2), 1 / CFG.dt)
            c = int(table.classify(f)[0])
            neighbours = {lab[(v, h, round(m - 0.001, 3))], lab[(v, h, round(m + 0.001, 3))]}
            hits += c in neighbours
            total += 1
            assert table.member_closed_loop_radius(_sim(v, h, m), c) < 1.0
    assert hits / total >= 0.9


def test_table_is_cached_and_rebuilt_when_an_input_changes(table, tmp_path):
    first = build_table(CFG, cache=tmp_path)
    again = build_table(CFG, cache=tmp_path)
    assert not first.loaded_from_cache and again.loaded_from_cache
    assert again.key == first.key == table.key
    np.testing.assert_array_equal(again.K, first.K)
    changed = build_table(TableConfig(grid=CFG.grid, process_noise_n=0.005), cache=tmp_path)
    assert changed.key != first.key and not changed.loaded_from_cache


def test_competitive_clustering_and_lvq1_on_separated_blobs():
    rng = np.random.default_rng(0)
    centres = np.array([[10.0, 40.0], [20.0, 60.0], [30.0, 90.0]])
    X = np.vstack([c + rng.standard_normal((30, 2)) for c in centres])
    truth = np.repeat(np.arange(3), 30)
    W, labels = competitive_clustering(X, 3, seed=1)
    for c in range(3):  # each found class is one blob; centres are the member means
        assert np.unique(truth[labels == c]).size == 1
        np.testing.assert_allclose(W[c], X[labels == c].mean(axis=0))
    net = LVQ1(3).fit(X, labels, epochs=20)
    assert net.score(X, labels) == 1.0
    assert net.linear_layer.shape == (3, 3)


def test_online_controller_switches_after_a_payload_change(table, tmp_path):
    env = gym.make("vibrogym/InvertedL-v1", scenario="payload_change_20g", episode_length_s=4.0)
    ctrl = LVQSwitchingController.from_env(env, window=256, grid=CFG.grid, cache=tmp_path)
    c0 = ctrl.current
    assert c0 == int(
        table.classify(apparent_frequency(plant.natural_frequencies(0.1, 0.1, 0.002, 2), 200.0))[0]
    )
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(600):
        obs, *_ = env.step(ctrl.act(obs))
    info = ctrl.episode_info()
    f20 = apparent_frequency(plant.natural_frequencies(0.1, 0.1, 0.020, 2), 200.0)
    assert info["class"] == int(table.classify(f20)[0]) != c0
    assert info["switches"] >= 1
    # closed-loop spectra: the damped first mode reads low, the second within 5 %
    _, f1, f2, c_last = info["history"][-1]
    assert c_last == info["class"]
    assert f2 == pytest.approx(f20[1], rel=0.05) and f1 == pytest.approx(f20[0], rel=0.15)


def test_decay_and_damping_agree_with_python_control_damp():
    """decay_and_damping against control.damp (wn, zeta from ln z / dt) on a random stable
    discrete system, including a real negative pole; tolerance 1e-9 relative (both are the
    same closed form in double precision)."""
    from vibrogym.baselines.pole_region import decay_and_damping

    sys = control.drss(7, 1, 1, dt=0.01)
    sys = control.ss(
        np.block([[sys.A, np.zeros((7, 1))], [np.zeros((1, 7)), -0.5]]),
        np.ones((8, 1)),
        np.ones((1, 8)),
        0,
        0.01,
    )
    wn, zeta, poles = control.damp(sys, doprint=False)
    sigma, z = decay_and_damping(poles, 0.01)
    np.testing.assert_allclose(sigma, zeta * wn, rtol=1e-9)
    np.testing.assert_allclose(z, zeta, rtol=1e-9)
    region = PoleRegion.achieved_by(poles, 0.01)
    assert region.contains(poles, 0.01)
    assert not PoleRegion(region.min_decay_rate * 1.01).contains(poles, 0.01)
    assert region.radius(0.01) == pytest.approx(np.abs(poles).max(), rel=1e-12)


def test_weight_search_raises_when_no_weight_reaches_the_region():
    from vibrogym.baselines.pole_region import weight_into_region
    from vibrogym.errors import ParameterError

    with pytest.raises(ParameterError, match="rho_min"):  # a loop whose pole never moves
        weight_into_region(lambda r: r, lambda r: [np.array([0.999])], PoleRegion(10.0), 0.005)
    rho, _ = weight_into_region(
        lambda r: r,
        lambda r: [np.array([np.exp(-0.005 * 8.0 / r)])],
        PoleRegion(4.0),
        0.005,
        factor=2.0,
    )
    assert rho == 2.0  # decay 8 / rho >= 4: the largest power of two is 2
