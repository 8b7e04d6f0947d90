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

* evaluated in the frequency domain on the **sampled simulation model** (the converged GSLS
  finite-element model of the same PDE that the env runs; within 0.03 dB of the exact
  reference response on 1-500 rad/s for the strain): the closed-loop tip-force-to-strain
  and tip-force-to-tip-deflection responses at the first three resonance peaks against the
  open loop (dB), and the robust-stability test ``max_w |T Delta| < 1`` with
  ``Delta = P_sim / P_model - 1`` the relative error of the sampled control channel and ``T``
  the complementary sensitivity of the nominal (design-model) loop;
* simulated in time on the simulation model (the env, impulse scenario): return, strain
  and tip-deflection RMS, peak voltage; and checked for closed-loop stability on it
  (eigenvalues of the sampled loop).

Why the sampled simulation model and not the continuous reference response. The thesis
evaluates continuous controllers on the reference frequency response. Ours are discrete
(1 kHz, the env's rate), designed on the design model *as the env samples it*
(:func:`vibrogym.baselines.structural.sampled_plant`: the observation after a step holds
``D u[k]``, so a feedthrough reaches the controller one sample late, while a smooth response
arrives through the zero-order hold, about half a sample late). How much of the
voltage-to-strain response is "feedthrough" is not determined by the continuous response
alone, and with the resonant ``G_u`` of the default beam the difference moves the
closed-loop peaks by several dB: the earlier approximation (nominal discrete loop times the
continuous relative error) was up to 7 dB off the exact sampled loop. On the simulation
model the sampled loop is exact, and the robust-stability test is then the exact small-gain
condition for the loop the env runs (nominal loop stable and ``|T Delta| < 1`` on the unit
circle imply a stable loop with the simulation model). The thesis ran its time simulations
on a high-order (n = 11) Method-1 model for the same reason: the reference exists only as a
frequency response.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from vibrogym.baselines.lqg import LQGController
from vibrogym.envs import catalog
from vibrogym.envs.adapters import CoreEnv
from vibrogym.plants import beam as plant
from vibrogym.rollout import rollout

R2_VALUES = (1.0, 0.1, 0.01)
MODELS = plant.DESIGN_MODELS
ENV_ID = catalog.id_of("ViscoelasticBeam")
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
    A[:n, :n], A[:n, n : n + m] = dmodel.Ad, 0.0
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
    d = u.design_model(model=model, coordinates="model").discretize(u.dt)
    perf = u.performance_model(model=model, coordinates="model").discretize(u.dt)
    A, B, C, G, Cz = augmented_design(d, perf)
    Q, R = u.cost_weights()
    noise = u.design_noise()
    if r1 is None:
        r1 = float(np.asarray(noise["disturbance_std"]).ravel()[0]) ** 2
    v = float(r2) * float(np.asarray(noise["sensor_std"]).ravel()[0]) ** 2
    return LQGController(
        A,
        B,
        C,
        None,
        Q,
        R,
        np.array([[r1]]),
        np.array([[v]]),
        G=G,
        action_scale=u.action_scale,
        dt=u.dt,
        name=f"lqg_{model}_R2={r2:g}",
        Cz=Cz,
    )


def _freq(sys, z):
    """Frequency response of a SISO discrete ``control.StateSpace`` at the points ``z``."""
    A, B, C, D = (np.asarray(x) for x in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(zz * eye - A, B) + D)[0, 0] for zz in z])


def _sampled(model, row: int, scale: float, disturbance: bool = False):
    """``control.StateSpace`` of output ``row`` (times ``scale``) from ``u`` (or from ``d``) of
    the discrete ``model``, as the env samples it (:func:`sampled_plant`)."""
    from vibrogym.baselines.structural import sampled_plant
    from vibrogym.plants.linear import DiscreteModel

    C, D, F = (scale * M[row : row + 1] for M in (model.C, model.D, model.F))
    if disturbance:
        return sampled_plant(DiscreteModel(model.Ad, model.Ed, model.Bd, C, F, D, model.dt))
    return sampled_plant(DiscreteModel(model.Ad, model.Bd, model.Ed, C, D, F, model.dt))


def sampled_channels(model, dt: float) -> dict:
    """Sampled SISO channels of a continuous beam model (outputs ``[strain, w(xs), w(L)]``,
    strain in strain): ``{"strain": (from u, from d), "tip": (from u, from d)}``, strain in
    microstrain, tip deflection in m."""
    d = model.discretize(dt)
    return {
        "strain": (_sampled(d, 0, MICROSTRAIN), _sampled(d, 0, MICROSTRAIN, True)),
        "tip": (_sampled(d, 2, 1.0), _sampled(d, 2, 1.0, True)),
    }


def frequency_evaluation(
    ctrl: LQGController, model_ct, true_channels: dict, omega, dt, peaks, band: float = 0.15
) -> dict:
    """Closed-loop evaluation of a discrete controller against a "true" sampled plant.

    Parameters
    ----------
    ctrl : the designed controller (``as_statespace``: strain (microstrain) -> V).
    model_ct : continuous design model (strain in microstrain); its sampled form is the
        nominal loop.
    true_channels : :func:`sampled_channels` of the true plant (the simulation model).
    omega : (k,) rad/s, below the Nyquist frequency ``pi / dt``.
    peaks : resonance frequencies (rad/s); ``band`` the relative half-width searched.

    Returns
    -------
    dict: ``open_db``, ``closed_db`` (strain peak levels, dB re 1 microstrain/N),
    ``attenuation_db`` (open minus closed), ``tip_attenuation_db`` (the same for the tip
    deflection), ``rs`` (``max |T Delta|``), ``rs_omega`` (where), ``S`` (k,) the true
    sensitivity.
    """
    from vibrogym.baselines.structural import sampled_plant

    z = np.exp(1j * omega * dt)
    P = _freq(sampled_plant(model_ct.discretize(dt)), z)
    K = _freq(ctrl.as_statespace(dt), z)
    Pu, Pd = (_freq(c, z) for c in true_channels["strain"])
    Tu, Td = (_freq(c, z) for c in true_channels["tip"])
    L = -P * K  # positive-feedback controller u = K y
    T = L / (1.0 + L)
    delta = Pu / P - 1.0
    S_true = 1.0 / (1.0 - Pu * K)
    Y = Pd * S_true
    tip = Td + Tu * K * Y

    def peak_db(resp):
        return np.array(
            [20 * np.log10(np.abs(resp[np.abs(omega / wk - 1.0) <= band]).max()) for wk in peaks]
        )

    td = np.abs(T * delta)
    i = int(np.argmax(td))
    return {
        "open_db": peak_db(Pd),
        "closed_db": peak_db(Y),
        "attenuation_db": peak_db(Pd) - peak_db(Y),
        "tip_attenuation_db": peak_db(Td) - peak_db(tip),
        "rs": float(td[i]),
        "rs_omega": float(omega[i]),
        "S": S_true,
    }


@dataclass
class StudyRow:
    """One controller of the study (see the module docstring for the columns)."""

    model: str
    r2: float
    attenuation_db: tuple  # strain, peaks 1-3, sampled simulation model
    tip_attenuation_db: tuple  # tip deflection, peaks 1-3, sampled simulation model
    rs: float  # max |T Delta|, Delta the sampled simulation model's relative error
    rs_omega: float  # rad/s
    s_peak_db: float  # max |S| of the true sampled loop (dB), up to Nyquist
    sim_radius: float  # largest |z| of the sampled loop with the simulation model
    episode_return: float
    strain_rms: float  # microstrain
    tip_rms_mm: float
    voltage_peak: float  # V


def run_study(
    models=MODELS,
    r2_values=R2_VALUES,
    *,
    cost_output: str = "strain",
    seed: int = 0,
    episode_length_s: float = 5.0,
    n_freq: int = 1500,
    scenario: str = "impulse",
):
    """Run the study with the env's ``cost_output`` (``"strain"``: the thesis's task, eq.
    5.23; ``"tip"``: the env's default); returns ``(rows, open_row)`` (``open_row`` the open
    loop's time data)."""
    import control

    env = gym.make(ENV_ID, episode_length_s=episode_length_s, cost_output=cost_output)
    u = env.unwrapped
    if not isinstance(u, CoreEnv):
        raise TypeError(f"{ENV_ID} is not a vibrogym CoreEnv (no design interface)")
    dt = u.dt
    omega = np.geomspace(1.0, 0.98 * np.pi / dt, int(n_freq))
    peaks = plant.resonance_peaks(plant.DEFAULT_PARAMS, 3)
    omega = np.unique(
        np.concatenate([omega, np.concatenate([wk * np.linspace(0.85, 1.15, 301) for wk in peaks])])
    )
    sim = plant.simulation_model(plant.DEFAULT_PARAMS)
    channels = sampled_channels(sim, dt)

    def time_row(ctrl):
        ep = rollout(env, ctrl, seed=seed, options={"name": scenario})
        return (
            float(ep.episode_return),
            float(np.sqrt(np.mean(ep.infos["strain_true"] ** 2))),
            1e3 * float(np.sqrt(np.mean(ep.infos["deflection_tip"] ** 2))),
            float(np.abs(ep.infos["voltage"]).max()),
        )

    from vibrogym.baselines import make, physical

    open_row = dict(
        zip(
            ("episode_return", "strain_rms", "tip_rms_mm", "voltage_peak"),
            time_row(make("open_loop", env)),
        )
    )
    rows = []
    for name in models:
        model_ct = u.design_model(model=name, coordinates="model")
        for r2 in r2_values:
            ctrl = design_lqg(env, name, r2)
            fe = frequency_evaluation(ctrl, model_ct, channels, omega, dt, peaks)
            loop = control.feedback(channels["strain"][0], ctrl.as_statespace(dt), sign=+1)
            radius = float(np.abs(loop.poles()).max())
            ret, s_rms, t_rms, v_pk = time_row(physical(env, ctrl))  # fed microstrain
            rows.append(
                StudyRow(
                    name,
                    float(r2),
                    tuple(float(a) for a in fe["attenuation_db"]),
                    tuple(float(a) for a in fe["tip_attenuation_db"]),
                    fe["rs"],
                    fe["rs_omega"],
                    float(20 * np.log10(np.abs(fe["S"]).max())),
                    radius,
                    ret,
                    s_rms,
                    t_rms,
                    v_pk,
                )
            )
    env.close()
    return rows, open_row


def format_table(rows, open_row, markdown: bool = False) -> str:
    """The study as a text (or Markdown) table."""
    head = [
        "model",
        "R2",
        "strain att. peak 1/2/3 (dB)",
        "tip att. peak 1/2/3 (dB)",
        "max|T Delta|",
        "at (rad/s)",
        "max|S| (dB)",
        "sim |z|max",
        "return",
        "strain RMS (ue)",
        "tip RMS (mm)",
        "V peak",
    ]
    body = [
        [
            "open loop",
            "-",
            "0 / 0 / 0",
            "0 / 0 / 0",
            "-",
            "-",
            "-",
            "-",
            f"{open_row['episode_return']:.4g}",
            f"{open_row['strain_rms']:.3f}",
            f"{open_row['tip_rms_mm']:.3f}",
            "0",
        ]
    ]
    for r in rows:
        body.append(
            [
                r.model,
                f"{r.r2:g}",
                " / ".join(f"{a:.1f}" for a in r.attenuation_db),
                " / ".join(f"{a:.1f}" for a in r.tip_attenuation_db),
                f"{r.rs:.3g}",
                f"{r.rs_omega:.0f}",
                f"{r.s_peak_db:.1f}",
                f"{r.sim_radius:.4f}",
                f"{r.episode_return:.4g}",
                f"{r.strain_rms:.3f}",
                f"{r.tip_rms_mm:.3f}",
                f"{r.voltage_peak:.0f}",
            ]
        )
    if markdown:
        head = [h.replace("|", "\\|") for h in head]  # literal bars inside cells
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(b) + " |" for b in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*b) for b in body])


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
    per_peak = []
    for wk in peaks:
        w = np.linspace(0.9 * wk, 1.1 * wk, 401)
        g = np.abs(MICROSTRAIN * plant.reference_frequency_response(w, p)[:, 0, :]).max(axis=0)
        per_peak.append(20 * np.log10(g / np.abs(H0)))
    heights = np.array(per_peak)
    w = np.geomspace(5.0, 350.0, 4000)
    gu = np.abs(MICROSTRAIN * plant.reference_frequency_response(w, p)[:, 0, 0])
    mins = argrelmin(gu)[0]
    return {
        "peaks": peaks,
        "gu_peak_db": heights[:, 0],
        "gd_peak_db": heights[:, 1],
        "gu_antiresonances": w[mins],
        "gu_antiresonance_db": 20 * np.log10(gu[mins] / abs(H0[0])),
        "gu_static": float(H0[0]),
        "gd_static": float(H0[1]),
    }


def format_plant_summary(summary: dict) -> str:
    """:func:`plant_summary` as Markdown-compatible lines."""
    f = lambda a, fmt: ", ".join(fmt.format(x) for x in a)  # noqa: E731
    return "\n".join(
        [
            f"resonance peaks (rad/s): {f(summary['peaks'], '{:.1f}')}",
            f"G_u (voltage -> strain): static {summary['gu_static']:.4g} microstrain/V; peaks "
            f"{f(summary['gu_peak_db'], '{:+.1f}')} dB over static; anti-resonances "
            f"{f(summary['gu_antiresonances'], '{:.1f}')} rad/s at "
            f"{f(summary['gu_antiresonance_db'], '{:+.1f}')} dB",
            f"G_d (tip force -> strain): static {summary['gd_static']:.4g} microstrain/N; peaks "
            f"{f(summary['gd_peak_db'], '{:+.1f}')} dB over static",
        ]
    )
