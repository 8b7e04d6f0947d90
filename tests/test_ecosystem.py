"""Outside clients: Gymnasium's spec serialisation, Minari datasets, python-control designs."""

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import vibrogym
from vibrogym import baselines
from vibrogym.envs import ENV_IDS

IDS = [e for e in gym.registry if e.startswith("vibrogym/")]


def test_every_registered_id_is_covered():
    assert sorted(IDS) == sorted(ENV_IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_spec_to_json_round_trips(env_id):
    """``to_json`` used to fail on the ``functools.partial`` vector entry point."""
    spec = gym.spec(env_id)
    again = EnvSpec.from_json(spec.to_json())
    assert again == spec and isinstance(again.vector_entry_point, str)
    # the spec read back builds both envs (its string entry points resolve)
    with gym.make(again, episode_length_s=0.1) as env:
        assert env.spec.id == env_id
    venv = gym.make_vec(
        env_id, num_envs=2, vectorization_mode="vector_entry_point", episode_length_s=0.1
    )
    assert venv.num_envs == 2
    venv.close()


def test_made_env_spec_with_kwargs_serialises():
    with gym.make("vibrogym/InvertedL-v1", tip_mass=0.01, scenario="impulse") as env:
        again = EnvSpec.from_json(env.spec.to_json())
    assert again.kwargs == {"tip_mass": 0.01, "scenario": "impulse"}


@pytest.mark.filterwarnings("error:Action is not in action space")
def test_minari_records_a_dataset(tmp_path, monkeypatch):
    """Record two LQG episodes with ``minari.DataCollector`` (optional extra ``minari``);
    the stored steps equal a rollout of the same controller and seeds without Minari. The
    baselines return float32 actions, the action space's dtype: Minari's per-step check
    ("Action is not in action space", which float64 actions set off) is an error here."""
    minari = pytest.importorskip("minari")
    pytest.importorskip("jax")  # minari[create]: the collector's episode buffers
    pytest.importorskip("h5py")  # minari[hdf5]: the storage
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))

    def make():
        return gym.make("vibrogym/InvertedL-v1", episode_length_s=0.5, scenario="impulse")

    env = minari.DataCollector(make(), record_infos=False)
    ctrl = baselines.make("lqg", env.env)
    for seed in (0, 1):
        vibrogym.rollout(env, ctrl, seed=seed)
    with pytest.warns(UserWarning):  # no description / eval env given: Minari warns
        ds = env.create_dataset(dataset_id="vibrogym/invertedl-lqg-v0", algorithm_name="lqg")
    assert ds.total_episodes == 2 and ds.total_steps == 2 * 100  # 0.5 s at 200 Hz
    assert ds.spec.action_space.dtype == np.float32
    assert ds.spec.env_spec.id == "vibrogym/InvertedL-v1"
    reference = make()
    for seed, episode in zip((0, 1), ds.iterate_episodes()):
        ep = vibrogym.rollout(reference, ctrl, seed=seed)
        np.testing.assert_array_equal(episode.actions, np.asarray(ep.actions))
        np.testing.assert_allclose(episode.rewards, ep.rewards, rtol=1e-6)
        np.testing.assert_array_equal(episode.observations[1:], np.asarray(ep.observations[1:]))
    assert ds.recover_environment().spec.id == "vibrogym/InvertedL-v1"


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("sampled", [False, True])
def test_python_control_dlqr_works_on_the_published_design_model(env_id, sampled):
    """``control.dlqr(Ad, Bd, Qx, R)`` with its default (SLICOT) method on the published
    (scaled) design model: it failed in the modal / physical coordinates ("poor scaling").
    The gain is the one of the env's own coordinates, mapped by the state scale
    (``u = -K x``, ``x_model = S x``), and so are the closed-loop poles (SciPy's solver on
    those coordinates, rtol 1e-6).

    ``Qx = C.T @ Q @ C`` is symmetrised first: python-control 0.10 tests symmetry with an
    absolute tolerance (``M - M.T < eps``), which a product symmetric to rounding fails as
    soon as its entries exceed about 1 (the beam's sampled model: entries up to 1.3e3,
    asymmetry 4.4e-16 with numpy 2.4), so whether the unsymmetrised product passes depends on
    the BLAS kernel, not on the model."""
    import control

    u = gym.make(env_id).unwrapped
    Q, R = u.cost_weights()
    scaled, raw = u.design_model(), u.design_model(coordinates="model")
    d, d0 = scaled.discretize(u.dt), raw.discretize(u.dt)
    if sampled:
        d, d0 = d.sampled(), d0.sampled()
    Qs = d.C.T @ Q @ d.C
    K, _, poles = control.dlqr(d.Ad, d.Bd, (Qs + Qs.T) / 2, R)
    Qx = d0.C.T @ Q @ d0.C
    K0, _, poles0 = control.dlqr(d0.Ad, d0.Bd, (Qx + Qx.T) / 2, R, method="scipy")
    S = np.concatenate([scaled.state_scale, np.ones(d.Ad.shape[0] - scaled.n_states)])
    np.testing.assert_allclose(K, K0 * S[None, :], rtol=1e-6, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(
        np.sort_complex(poles), np.sort_complex(poles0), rtol=1e-6, atol=1e-12
    )  # the sampled form's poles at z = 0

    # repeated poles (the two sensors' identical anti-aliasing filters) swap order at
    # rounding level: sort by rounded parts
    def ordered(p):
        return p[np.lexsort((np.round(p.imag, 6), np.round(p.real, 6)))]

    np.testing.assert_allclose(ordered(scaled.poles()), ordered(raw.poles()), rtol=1e-9)
    w = np.logspace(0, 3.5, 7)
    H = raw.frequency_response(w)
    np.testing.assert_allclose(
        scaled.frequency_response(w), H, rtol=1e-9, atol=1e-12 * np.abs(H).max()
    )  # structural zeros: ~1e-20


#: Per env: the env keywords of the README recipe's check and the bundled nominal LQG (the
#: AMB's is ``lqg_amb``, designed for the bare rotor: the rig's PD off).
NOMINAL_LQG = {
    "vibrogym/InvertedL-v1": ({}, "lqg"),
    "vibrogym/ViscoelasticBeam-v1": ({}, "lqg"),
    "vibrogym/AMBSpindle-v1": ({"internal_controller": False}, "lqg_amb"),
}


def _readme_recipe():
    """The README's python-control block (between its ``python-control`` markers), run:
    its namespace (it prints the beam's cost once)."""
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    block = re.search(
        r"<!-- python-control:start -->\n```python\n(.*?)```\n"
        r"<!-- python-control:end -->",
        text,
        re.S,
    )
    assert block, "README.md lost its python-control block"
    namespace: dict = {}
    exec(compile(block.group(1), "README.md:python-control", "exec"), namespace)
    return namespace


def test_readme_recipe_covers_every_env():
    assert sorted(NOMINAL_LQG) == sorted(IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_readme_python_control_lqg_is_the_bundled_lqg(env_id, capsys):
    """The README's recipe (python-control's ``dlqr`` on the performance output, ``dlqe``
    on the exactly symmetric design noise, the current estimator) plays like the bundled
    nominal LQG: the same episode cost, seed 0, within 1e-6 relative (the acceptance bound
    is 1e-3). Both solve the same two Riccati equations, by different solvers (SLICOT /
    SciPy) in different coordinates (scaled / modal, the AMB's in micrometres), so the
    gains differ at solver rounding: measured 4e-16 (inverted L), 1.2e-10 (beam), 1.6e-8
    (AMB) on the cost. Weighing the measured output instead (the README's earlier recipe)
    differs by far more on the beam, 4.1x, which the second assertion checks."""
    import control  # noqa: F401  (the recipe's import; a core dependency)

    recipe = _readme_recipe()["python_control_lqg"]
    capsys.readouterr()
    kwargs, name = NOMINAL_LQG[env_id]
    env = gym.make(env_id, **kwargs)
    ours = recipe(env, seed=0)
    bundled = -vibrogym.rollout(env, baselines.make(name, env), seed=0).episode_return
    assert ours == pytest.approx(bundled, rel=1e-6)
    if env_id == "vibrogym/ViscoelasticBeam-v1":  # the measured strain is not what is scored
        u = env.unwrapped
        Q, R = u.design_weights()
        d = u.design_model().discretize(u.dt).sampled()
        Cz = u.performance_model().discretize(u.dt).sampled().C
        assert not np.allclose(d.C.T @ Q @ d.C, Cz.T @ Q @ Cz, rtol=0.1, atol=0)


@pytest.mark.parametrize("env_id", IDS)
def test_design_noise_matrices_are_exactly_symmetric(env_id):
    """``design_noise()``'s ``W`` and ``V`` and every discretized design model's
    ``process_noise_covariance(W)`` (scaled and model coordinates, held and sampled forms)
    are symmetric bit for bit, so python-control's absolute symmetry test (machine epsilon)
    passes whatever the entries' size, and ``control.dlqe`` solves with them; the
    covariance is ``Ed W Ed'`` (to rounding) and the design noise is the documented std's."""
    import control

    u = gym.make(env_id).unwrapped
    noise = u.design_noise()
    W, V = noise["W"], noise["V"]
    np.testing.assert_array_equal(W, np.diag(np.atleast_1d(noise["disturbance_std"]) ** 2))
    np.testing.assert_array_equal(V, np.diag(np.atleast_1d(noise["sensor_std"]) ** 2))
    for coords in ("scaled", "model"):
        held = u.design_model(coordinates=coords).discretize(u.dt)
        for d in (held, held.sampled()):
            Wx = d.process_noise_covariance(W)
            np.testing.assert_array_equal(Wx, Wx.T)
            np.testing.assert_allclose(
                Wx, d.Ed @ W @ d.Ed.T, rtol=1e-14, atol=1e-15 * np.abs(Wx).max()
            )
            L, P, _ = control.dlqe(d.Ad, np.eye(len(d.Ad)), d.C, Wx, V)
            assert np.all(np.isfinite(L)) and np.all(
                np.linalg.eigvalsh((P + P.T) / 2) > -1e-9 * np.abs(P).max()
            )
