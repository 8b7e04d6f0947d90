"""The beam LQG study of the thesis (Norlander 2014, ch. 5.3.2; digest section 1).

LQG controllers are designed on each order-6 reduced model (Method 1, Method 2, subspace)
with the measurement-noise intensity ``R2`` in {1, 0.1, 0.01} and identical ``Q1, Q2`` (the
reward weights of the env with ``cost_output``: for the thesis's task ``"strain"``, 1 per
microstrain^2 and 1/100^2 per V^2; for ``"tip"``, 1/(10 mm)^2 on the tip deflection) and
``R1`` (the env's design disturbance, a tip force of 0.05 N std per sample). ``R2`` is in
units of the env's fictitious design sensor variance, (10 microstrain)^2 (the thesis prints
no unit; ``R2 = 1`` is the env's default LQG). The Kalman filter always uses the strain;
the LQR weighs the env's performance output (:meth:`performance_model`). Each controller is
then

* evaluated on the **reference model** (the exact infinite-dimensional frequency response)
  in the frequency domain: the closed-loop tip-force-to-strain and tip-force-to-tip-deflection
  responses at the first three resonance peaks against the open loop (dB), and the
  robust-stability test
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


def augmented_design(dmodel, perf=None):
    """Discrete LQG design model as the env samples it, with the disturbance as noise.

    State ``[x, u[k-1], w[k-1]]``: ``x+ = Ad x + Bd u + Ed w``, ``y = C x + D u[k-1] +
    F w[k-1]`` (the ``w`` block only when ``F != 0``). Returns ``(A, B, C, G)``, and with
    ``perf`` (a discrete model on the same states: the performance output) also ``Cz``, the
    performance output after the step on the augmented state.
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
    if perf is None:
        return A, B, C, G
    return A, B, C, G, np.hstack([perf.C, perf.D] + ([perf.F] if has_f else []))


def design_lqg(env, model: str, r2: float, r1: float | None = None) -> LQGController:
    """LQG on design model ``model`` with measurement-noise variance ``r2`` times the env's
    design sensor variance (``design_noise()["sensor_std"]``, microstrain) and process-noise
    variance ``r1`` (N^2, default the env's design disturbance); the cost is the env's
    reward (``performance_model``, ``cost_weights``)."""
    u = env.unwrapped
    d = u.design_model(model=model).discretize(u.dt)
    A, B, C, G, Cz = augmented_design(d, u.performance_model(model=model).discretize(u.dt))
    Q, R = u.cost_weights()
    noise = u.design_noise()
    if r1 is None:
        r1 = float(np.asarray(noise["disturbance_std"]).ravel()[0]) ** 2
    v = float(r2) * float(np.asarray(noise["sensor_std"]).ravel()[0]) ** 2
    return LQGController(A, B, C, None, Q, R, np.array([[r1]]), np.array([[v]]), G=G,
                         action_scale=u.action_scale, dt=u.dt, name=f"lqg_{model}_R2={r2:g}",
                         Cz=Cz)


def _freq(sys, z):
    """Frequency response of a SISO discrete ``control.StateSpace`` at the points ``z``."""
    A, B, C, D = (np.asarray(x) for x in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(zz * eye - A, B) + D)[0, 0] for zz in z])


def frequency_evaluation(ctrl: LQGController, model_ct, G_true, omega, dt, peaks,
                         band: float = 0.15, H_true=None) -> dict:
    """Closed-loop evaluation of a discrete controller against a "true" plant.

    Parameters
    ----------
    ctrl : the designed controller (``as_statespace``: strain (microstrain) -> V).
    model_ct : continuous design model (microstrain); its sampled form is the nominal loop.
    G_true : (k, 2) complex, true ``[G_u, G_d]`` on ``omega`` (microstrain per V, per N).
    omega : (k,) rad/s, below the Nyquist frequency ``pi / dt``.
    peaks : resonance frequencies (rad/s); ``band`` the relative half-width searched.
    H_true : (k, 2) complex, optional: true ``[H_u, H_d]`` of the tip deflection (m per V,
    per N); adds ``tip_attenuation_db``.

    Returns
    -------
    dict: ``open_db``, ``closed_db`` (peak levels, dB re 1 microstrain/N), ``attenuation_db``
    (open minus closed), ``rs`` (``max |T Delta|``), ``rs_omega`` (where), ``S`` (k,), and
    ``tip_attenuation_db`` with ``H_true`` (the tip responds to the loop's command
    ``u = K y``: ``H_d + H_u K G_d S``).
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
    def peak_attenuation(open_resp, closed_resp):
        out = []
        for wk in peaks:
            sel = np.abs(omega / wk - 1.0) <= band
            out.append(20 * np.log10(np.abs(open_resp[sel]).max()
                                     / np.abs(closed_resp[sel]).max()))
        return np.array(out)

    open_db = np.array([20 * np.log10(np.abs(G_true[np.abs(omega / wk - 1.0) <= band, 1]).max())
                        for wk in peaks])
    attenuation = peak_attenuation(G_true[:, 1], Y)
    td = np.abs(T * delta)
    i = int(np.argmax(td))
    out = {"open_db": open_db, "closed_db": open_db - attenuation,
           "attenuation_db": attenuation, "rs": float(td[i]), "rs_omega": float(omega[i]),
           "S": S_true}
    if H_true is not None:
        tip = H_true[:, 1] + H_true[:, 0] * K * Y  # u = K y (positive-feedback convention)
        out["tip_attenuation_db"] = peak_attenuation(H_true[:, 1], tip)
    return out


@dataclass
class StudyRow:
    """One controller of the study (see the module docstring for the columns)."""

    model: str
    r2: float
    attenuation_db: tuple  # strain, peaks 1-3, reference model
    tip_attenuation_db: tuple  # tip deflection, peaks 1-3, reference model
    rs: float  # max |T Delta| on the reference model
    rs_omega: float  # rad/s
    sim_radius: float  # largest |z| of the sampled loop with the simulation model
    episode_return: float
    strain_rms: float  # microstrain
    tip_rms_mm: float
    voltage_peak: float  # V


def run_study(models=MODELS, r2_values=R2_VALUES, *, cost_output: str = "strain",
              seed: int = 0, episode_length_s: float = 5.0, n_freq: int = 1500,
              scenario: str = "impulse"):
    """Run the study with the env's ``cost_output`` (``"strain"``: the thesis's task, eq.
    5.23; ``"tip"``: the env's default); returns ``(rows, open_row)`` (``open_row`` the open
    loop's time data)."""
    import control

    from vibrogym.baselines.structural import sampled_plant

    env = gym.make(ENV_ID, episode_length_s=episode_length_s, cost_output=cost_output)
    u = env.unwrapped
    dt = u.dt
    omega = np.geomspace(1.0, 0.98 * np.pi / dt, int(n_freq))
    peaks = plant.resonance_peaks(plant.DEFAULT_PARAMS, 3)
    omega = np.unique(np.concatenate([omega, np.concatenate(
        [wk * np.linspace(0.85, 1.15, 301) for wk in peaks])]))
    ref = plant.reference_frequency_response(omega)
    G_ref, H_ref = MICROSTRAIN * ref[:, 0, :], ref[:, 2, :]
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

    from vibrogym.baselines import make

    open_row = dict(zip(("episode_return", "strain_rms", "tip_rms_mm", "voltage_peak"),
                        time_row(make("open_loop", env))))
    rows = []
    for name in models:
        model_ct = u.design_model(model=name)
        for r2 in r2_values:
            ctrl = design_lqg(env, name, r2)
            fe = frequency_evaluation(ctrl, model_ct, G_ref, omega, dt, peaks, H_true=H_ref)
            loop = control.feedback(sim_strain, ctrl.as_statespace(dt), sign=+1)
            radius = float(np.abs(loop.poles()).max())
            ret, s_rms, t_rms, v_pk = time_row(ctrl)
            rows.append(StudyRow(name, float(r2), tuple(float(a) for a in fe["attenuation_db"]),
                                 tuple(float(a) for a in fe["tip_attenuation_db"]),
                                 fe["rs"], fe["rs_omega"], radius, ret, s_rms, t_rms, v_pk))
    env.close()
    return rows, open_row


def format_table(rows, open_row, markdown: bool = False) -> str:
    """The study as a text (or Markdown) table."""
    head = ["model", "R2", "strain att. peak 1/2/3 (dB)", "tip att. peak 1/2/3 (dB)",
            "max|T Delta|", "at (rad/s)", "sim |z|max", "return", "strain RMS (ue)",
            "tip RMS (mm)", "V peak"]
    body = [["open loop", "-", "0 / 0 / 0", "0 / 0 / 0", "-", "-", "-",
             f"{open_row['episode_return']:.4g}", f"{open_row['strain_rms']:.3f}",
             f"{open_row['tip_rms_mm']:.3f}", "0"]]
    for r in rows:
        body.append([r.model, f"{r.r2:g}", " / ".join(f"{a:.1f}" for a in r.attenuation_db),
                     " / ".join(f"{a:.1f}" for a in r.tip_attenuation_db),
                     f"{r.rs:.3g}", f"{r.rs_omega:.0f}", f"{r.sim_radius:.4f}",
                     f"{r.episode_return:.4g}", f"{r.strain_rms:.3f}", f"{r.tip_rms_mm:.3f}",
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


def plant_summary(params=None, n_peaks: int = 3) -> dict:
    """Shape of the reference responses that the thesis's figures show (Fig. 5.6: G_d).

    Returns
    -------
    dict: ``peaks`` (rad/s, of ``|G_d|``); ``gu_peak_db``, ``gd_peak_db`` (each strain
    response's largest magnitude within +-10 % of each peak, dB over its own static gain);
    ``gu_antiresonances`` (rad/s, local minima of ``|G_u|`` on 5-350 rad/s) and
    ``gu_antiresonance_db`` (their depth, dB re static); ``gu_static``, ``gd_static``
    (microstrain per V, per N).
    """
    from scipy.signal import argrelmin

    p = plant.DEFAULT_PARAMS if params is None else params
    peaks = plant.resonance_peaks(p, n_peaks)
    H0 = MICROSTRAIN * plant.reference_frequency_response([0.0], p)[0, 0].real
    heights = []
    for wk in peaks:
        w = np.linspace(0.9 * wk, 1.1 * wk, 401)
        g = np.abs(MICROSTRAIN * plant.reference_frequency_response(w, p)[:, 0, :]).max(axis=0)
        heights.append(20 * np.log10(g / np.abs(H0)))
    heights = np.array(heights)
    w = np.geomspace(5.0, 350.0, 4000)
    gu = np.abs(MICROSTRAIN * plant.reference_frequency_response(w, p)[:, 0, 0])
    mins = argrelmin(gu)[0]
    return {"peaks": peaks, "gu_peak_db": heights[:, 0], "gd_peak_db": heights[:, 1],
            "gu_antiresonances": w[mins], "gu_antiresonance_db": 20 * np.log10(gu[mins] / abs(H0[0])),
            "gu_static": float(H0[0]), "gd_static": float(H0[1])}


def format_plant_summary(summary: dict) -> str:
    """:func:`plant_summary` as Markdown-compatible lines."""
    f = lambda a, fmt: ", ".join(fmt.format(x) for x in a)  # noqa: E731
    return "\n".join([
        f"resonance peaks (rad/s): {f(summary['peaks'], '{:.1f}')}",
        f"G_u (voltage -> strain): static {summary['gu_static']:.4g} microstrain/V; peaks "
        f"{f(summary['gu_peak_db'], '{:+.1f}')} dB over static; anti-resonances "
        f"{f(summary['gu_antiresonances'], '{:.1f}')} rad/s at "
        f"{f(summary['gu_antiresonance_db'], '{:+.1f}')} dB",
        f"G_d (tip force -> strain): static {summary['gd_static']:.4g} microstrain/N; peaks "
        f"{f(summary['gd_peak_db'], '{:+.1f}')} dB over static"])
