"""Tests of the LVQ classification switching baseline (offline table, classifier, online)."""

import control
import gymnasium as gym
import numpy as np
import pytest

import vibrogym  # noqa: F401
from vibrogym.baselines.lvq_switching import (LVQSwitchingController, TableConfig,
                                              antialias_filter, build_table)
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
    return plant.linear_model(p, cfg.check_modes, static_correction=True,
                              antialias=antialias_filter(cfg)).discretize(cfg.dt)


def test_every_grid_member_is_stable_with_its_class_controller(table):
    """Each member's own 6-mode simulation model in feedback with its class LQG: the poles of
    python-control's interconnection (independent of closed_loop_matrix) lie inside
    |z| <= region_radius."""
    assert table.n_classes >= 2
    for i, (v, h, m) in enumerate(CFG.grid):
        c = int(table.member_labels[i])
        sim = _sim(v, h, m)
        ctrl = ObserverController(*table.gains(c), action_scale=220.0)
        P = control.ss(sim.Ad, sim.Bd, sim.C, sim.D, CFG.dt)
        loop = control.feedback(P, ctrl.as_statespace(dt=CFG.dt), sign=+1)
        radius = np.abs(control.poles(loop)).max()
        assert radius <= CFG.region_radius + 1e-9
        assert radius == pytest.approx(table.member_radius[i], abs=1e-8)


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
    assert c0 == int(table.classify(apparent_frequency(
        plant.natural_frequencies(0.1, 0.1, 0.002, 2), 200.0))[0])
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
