"""The beam LQG study of the thesis (Norlander 2014, ch. 5.3.2; digest section 1).

LQG controllers are designed on each order-6 reduced model (Method 1, Method 2, subspace)
with the measurement-noise intensity ``R2`` in {1, 0.1, 0.01} (microstrain^2) and identical
``Q1, Q2`` (the env's reward weights: 1 per microstrain^2, 1/200^2 per V^2) and ``R1`` (the
env's design disturbance, a tip force of 0.05 N std per sample). Each controller is then

* evaluated on the **reference model** (the exact infinite-dimensional frequency response)
  in the frequency domain: the closed-loop tip-force-to-strain response at the first three
  resonance peaks against the open loop (dB), and the robust-stability test
  ``max_w |T(jw) Delta(jw)| < 1`` with ``Delta = G_ref / G_model - 1`` the relative model
  error of the control channel and ``T`` the complementary sensitivity of the nominal
  (design-model) loop;
* simulated in time on the **simulation model** (the env, impulse scenario): return,
  strain and tip-deflection RMS, peak voltage; and checked for closed-loop stability on it
  (eigenvalues of the sampled loop).

Sampled-data treatment. The controllers are discrete (1 kHz, the env's rate) and designed
on the design model *as the env samples it*
(:func:`vibrogym.baselines.structural.sampled_plant`: the observation after a step holds
``D u[k]``, so the feedthrough reaches the controller one sample late). In the frequency
domain the loop is ``L(w) = -P_model(e^{jwh}) K(e^{jwh}) (1 + Delta(jw))``: the nominal
discrete loop, exact, times the continuous relative error of the plant (the zero-order hold
and sampler factors cancel in the ratio below the Nyquist frequency). The disturbance
response is ``G_d,ref(jw) / (1 + L(w))``. This approximation is checked against the exact
sampled loop on the (state-space) simulation model in ``tests/test_beam_study.py``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

from vibrogym.baselines.lqg import LQGController
from vibrogym.plants import beam as plant
from vibrogym.rollout import rollout

R2_VALUES = (1.0, 0.1, 0.01)
MODELS = plant.DESIGN_MODELS
ENV_ID = "vibrogym/ViscoelasticBeam-v0"
MICROSTRAIN = 1e6


def augmented_design(dmodel):
    """Discrete LQG design model as the env samples it, with the disturbance as noise.

    State ``[x, u[k-1], w[k-1]]``: ``x+ = Ad x + Bd u + Ed w``, ``y = C x + D u[k-1] +
    F w[k-1]`` (the ``w`` block only when ``F != 0``). Returns ``(A, B, C, G)``.
    """
    n, m = dmodel.Bd.shape
    q = dmodel.Ed.shape[1]
    has_f = bool(np.any(dmodel.F))
    r = q if has_f else 0
    A = np.zeros((n + m + r, n + m + r))
    A[:n, :n], A[:n, n:n + m] = dmodel.Ad, 0.0
    B = np.vstack([dmodel.Bd, np.eye(m), np.zeros((r, m))])
    C = np.hstack([dmodel.C, dmodel.D] + ([dmodel.F] if has_f else []))
    G = np.vstack([dmodel.Ed, np.zeros((m, q))] + ([np.eye(q)] if has_f else []))
    return A, B, C, G


def design_lqg(env, model: str, r2: float, r1: float | None = None) -> LQGController:
    """LQG on design model ``model`` with measurement-noise variance ``r2`` (microstrain^2)
    and process-noise variance ``r1`` (N^2, default the env's design disturbance)."""
    u = env.unwrapped
    d = u.design_model(model=model, coordinates="model").discretize(u.dt)
    A, B, C, G = augmented_design(d)
    Q, R = u.cost_weights()
    if r1 is None:
        r1 = float(np.asarray(u.design_noise()["disturbance_std"]).ravel()[0]) ** 2
    return LQGController(A, B, C, None, Q, R, np.array([[r1]]), np.array([[float(r2)]]), G=G,
                         action_scale=u.action_scale, dt=u.dt, name=f"lqg_{model}_R2={r2:g}")


def _freq(sys, z):
    """Frequency response of a SISO discrete ``control.StateSpace`` at the points ``z``."""
    A, B, C, D = (np.asarray(x) for x in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(zz * eye - A, B) + D)[0, 0] for zz in z])


def frequency_evaluation(ctrl: LQGController, model_ct, G_true, omega, dt, peaks,
                         band: float = 0.15) -> dict:
    """Closed-loop evaluation of a discrete controller against a "true" plant.

    Parameters
    ----------
    ctrl : the designed controller (``as_statespace``: strain (microstrain) -> V).
    model_ct : continuous design model (microstrain); its sampled form is the nominal loop.
    G_true : (k, 2) complex, true ``[G_u, G_d]`` on ``omega`` (microstrain per V, per N).
    omega : (k,) rad/s, below the Nyquist frequency ``pi / dt``.
    peaks : resonance frequencies (rad/s); ``band`` the relative half-width searched.

    Returns
    -------
    dict: ``open_db``, ``closed_db`` (peak levels, dB re 1 microstrain/N), ``attenuation_db``
    (open minus closed), ``rs`` (``max |T Delta|``), ``rs_omega`` (where), ``S`` (k,).
    """
    from vibrogym.baselines.structural import sampled_plant

    z = np.exp(1j * omega * dt)
    P = _freq(sampled_plant(model_ct.discretize(dt)), z)
    K = _freq(ctrl.as_statespace(dt), z)
    L = -P * K
    Gm = model_ct.frequency_response(omega, inputs="u")[:, 0, 0]
    delta = G_true[:, 0] / Gm - 1.0
    T = L / (1.0 + L)
    S_true = 1.0 / (1.0 + L * (1.0 + delta))
    Y = G_true[:, 1] * S_true
    open_db, closed_db = [], []
    for wk in peaks:
        sel = np.abs(omega / wk - 1.0) <= band
        open_db.append(20 * np.log10(np.abs(G_true[sel, 1]).max()))
        closed_db.append(20 * np.log10(np.abs(Y[sel]).max()))
    td = np.abs(T * delta)
    i = int(np.argmax(td))
    return {"open_db": np.array(open_db), "closed_db": np.array(closed_db),
            "attenuation_db": np.array(open_db) - np.array(closed_db),
            "rs": float(td[i]), "rs_omega": float(omega[i]), "S": S_true}


@dataclass
class StudyRow:
    """One controller of the study (see the module docstring for the columns)."""

    model: str
    r2: float
    attenuation_db: tuple  # peaks 1-3, reference model
    rs: float  # max |T Delta| on the reference model
    rs_omega: float  # rad/s
    sim_radius: float  # largest |z| of the sampled loop with the simulation model
    episode_return: float
    strain_rms: float  # microstrain
    tip_rms_mm: float
    voltage_peak: float  # V


def run_study(models=MODELS, r2_values=R2_VALUES, *, seed: int = 0,
              episode_length_s: float = 5.0, n_freq: int = 1500, scenario: str = "impulse"):
    """Run the study; returns ``(rows, open_row)`` (``open_row`` the open loop's time data)."""
    import control

    from vibrogym.baselines.structural import sampled_plant

    env = gym.make(ENV_ID, episode_length_s=episode_length_s)
    u = env.unwrapped
    dt = u.dt
    omega = np.geomspace(1.0, 0.98 * np.pi / dt, int(n_freq))
    peaks = plant.resonance_peaks(plant.DEFAULT_PARAMS, 3)
    omega = np.unique(np.concatenate([omega, np.concatenate(
        [wk * np.linspace(0.85, 1.15, 301) for wk in peaks])]))
    G_ref = MICROSTRAIN * plant.reference_frequency_response(omega)[:, 0, :]
    sim = plant.simulation_model(plant.DEFAULT_PARAMS)
    sim_d = sim.discretize(dt)
    sim_strain = sampled_plant(type(sim_d)(sim_d.Ad, sim_d.Bd, sim_d.Ed, MICROSTRAIN * sim_d.C[:1],
                                           MICROSTRAIN * sim_d.D[:1], MICROSTRAIN * sim_d.F[:1],
                                           dt))

    def time_row(ctrl):
        ep = rollout(env, ctrl, seed=seed, options={"name": scenario})
        return (float(ep.episode_return), float(np.sqrt(np.mean(ep.infos["strain_true"] ** 2))),
                1e3 * float(np.sqrt(np.mean(ep.infos["deflection_tip"] ** 2))),
                float(np.abs(ep.infos["voltage"]).max()))

    from vibrogym.baselines import make, physical

    open_row = dict(zip(("episode_return", "strain_rms", "tip_rms_mm", "voltage_peak"),
                        time_row(make("open_loop", env))))
    rows = []
    for name in models:
        model_ct = u.design_model(model=name, coordinates="model")
        for r2 in r2_values:
            ctrl = design_lqg(env, name, r2)
            fe = frequency_evaluation(ctrl, model_ct, G_ref, omega, dt, peaks)
            loop = control.feedback(sim_strain, ctrl.as_statespace(dt), sign=+1)
            radius = float(np.abs(loop.poles()).max())
            ret, s_rms, t_rms, v_pk = time_row(physical(env, ctrl))  # fed microstrain
            rows.append(StudyRow(name, float(r2), tuple(float(a) for a in fe["attenuation_db"]),
                                 fe["rs"], fe["rs_omega"], radius, ret, s_rms, t_rms, v_pk))
    env.close()
    return rows, open_row


def format_table(rows, open_row, markdown: bool = False) -> str:
    """The study as a text (or Markdown) table."""
    head = ["model", "R2", "att. peak 1 (dB)", "att. peak 2 (dB)", "att. peak 3 (dB)",
            "max|T Delta|", "at (rad/s)", "sim |z|max", "return", "strain RMS (ue)",
            "tip RMS (mm)", "V peak"]
    body = [["open loop", "-", "0", "0", "0", "-", "-", "-", f"{open_row['episode_return']:.2f}",
             f"{open_row['strain_rms']:.3f}", f"{open_row['tip_rms_mm']:.3f}", "0"]]
    for r in rows:
        body.append([r.model, f"{r.r2:g}", *(f"{a:.1f}" for a in r.attenuation_db),
                     f"{r.rs:.3g}", f"{r.rs_omega:.0f}", f"{r.sim_radius:.4f}",
                     f"{r.episode_return:.2f}", f"{r.strain_rms:.3f}", f"{r.tip_rms_mm:.3f}",
                     f"{r.voltage_peak:.0f}"])
    if markdown:
        head = [h.replace("|", "\\|") for h in head]  # literal bars inside cells
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(b) + " |" for b in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*b) for b in body])


def rows_as_dicts(rows) -> list[dict]:
    return [asdict(r) for r in rows]
