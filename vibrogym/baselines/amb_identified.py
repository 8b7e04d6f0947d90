"""H-infinity designed on the PBSID-identified AMB model (Balini et al. 2010, sec. IV-V).

The source identifies each plane by PBSID-opt from closed-loop data (order 8: rigid body,
bending mode, amplifiers) and designs its H-infinity controller on that model, not on first
principles. Here:

1. :func:`closed_loop_records`: the paper's experiment on the simulated rig (its PD inside,
   a PRBS low-passed at 800 Hz of +-0.05 A on the two currents of one plane, 10 kHz, sensor
   noise 0.2 um; one env copy per plane), FIR-decimated by 6 to 1.67 kHz
   (docs/amb.md, "Closed-loop identification").
2. :func:`identified_plane`: ``pbsid_opt(u, y, 20, 20, order=8)``, converted to continuous
   time by the matrix logarithm (exact inverse of the zero-order hold), outputs in um.
3. :func:`design_identified_hinf`: the mixed-sensitivity design of
   :func:`~vibrogym.baselines.amb.design_hinf` (same ``W_p``; ``W_u`` by
   :func:`~vibrogym.baselines.amb.cover_error`) on

   * ``"full"``: the identified order-8 model itself, ``W_u`` covering what the model lacks
     at the control rate, half a sample of delay: ``|G_id (e^{-s dt/2} - 1)|``;
   * ``"reduced"``: its balanced truncation to order 4 (python-control ``balred``: the two
     unstable rigid poles kept, the stable part truncated), ``W_u`` covering
     ``|G_id e^{-s dt/2} - G_red|`` (bending mode and amplifiers as additive uncertainty,
     the source's construction);

   each discretized by Tustin at the env's rate pre-warped at the identified bending
   frequency.

Registered as ``hinf_identified`` and ``hinf_identified_reduced``; the identification runs
once per (plant parameters, seed) in a process (about 10 s).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

from vibrogym.baselines.amb import AMB, UM, _design, _wrap, cover_error
from vibrogym.baselines.hinf import LinearController, additive_error, mixed_sensitivity
from vibrogym.baselines.hinf import performance_weight
from vibrogym.baselines.registry import register
from vibrogym.errors import ParameterError, check_choice, check_range
from vibrogym.plants.amb import AMBParams

__all__ = ["closed_loop_records", "identified_plane", "reduce_model", "design_identified_hinf"]

FAST_HZ, DECIMATE = 10000.0, 6
PLANES = {"x": (0, [0, 1]), "y": (1, [2, 3])}  # env copy, gap/current axes


def closed_loop_records(
    params: AMBParams,
    n_id: int = 6000,
    *,
    amplitude_a: float = 0.05,
    sensor_noise_m: float = 0.2e-6,
    seed: int = 3,
):
    """Closed-loop identification records at 10 kHz (see the module docstring).

    Returns ``(U, Y, Y0, y_eq)``: commands (A about the weight current, excitation
    included), measured and noise-free gaps (m), each ``(n_fast, 2, 4)`` (copy 0 excites the
    horizontal plane, copy 1 the vertical), ``n_fast = 6 n_id + 240``; ``y_eq`` the
    equilibrium gaps (m). Seeds: PRBS ``seed``, copies ``seed + 8``, ``seed + 9``, process
    noise ``seed + 2`` (the defaults give ``tests/test_pbsid.py``'s data).

    Raises
    ------
    ParameterError
        When the rotor touched the backup bearing (excitation too large).
    """
    from vibrogym.envs.amb import AMBSpindleCore
    from vibrogym.identification.excitation import filtered_prbs

    n_fast = int(n_id) * DECIMATE + 240
    core = AMBSpindleCore(
        2,
        control_rate_hz=FAST_HZ,
        episode_length_s=n_fast / FAST_HZ + 1.0,
        sensor_noise_m=sensor_noise_m,
        scenario={"start_offset_std": 0.0},
        plant=dataclasses.asdict(params),
    )
    core.reset_copies(
        np.arange(2), [np.random.default_rng(seed + 8), np.random.default_rng(seed + 9)], None
    )
    w = filtered_prbs(n_fast, FAST_HZ, 800.0, amplitude_a, n_channels=2, seed=seed)
    y_eq = core.sim.s_eq[:6] @ core.sim.Ts.T
    U, Y, Y0 = (np.zeros((n_fast, 2, 4)) for _ in range(3))
    action = np.zeros((2, 4))
    noise_rng = np.random.default_rng(seed + 2)
    for k in range(n_fast):
        Y[k] = core.observe() * core.obs_map.scale  # the measured gaps (m) the PD acts on
        Y0[k] = core.y_true
        action[0, :2] = w[k] / core.params.current_limit
        action[1, 2:] = w[k] / core.params.current_limit
        core.step(action, noise_rng.standard_normal((2, 8)))
        U[k] = core.command
    if core.sim.touchdown.any():
        raise ParameterError(
            f"the rotor touched down during the identification experiment "
            f"(amplitude_a = {amplitude_a} A): lower the excitation"
        )
    return U, Y, Y0, y_eq


def _continuous(model):
    """Continuous model of a discrete ZOH model by the matrix logarithm of
    ``[[A, B], [0, I]]`` (its exact inverse), outputs scaled to um."""
    import control
    import scipy.linalg

    n, m = model.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:], M[n:, n:] = model.A, model.B, np.eye(m)
    L = np.real(scipy.linalg.logm(M)) / model.dt
    return control.ss(L[:n, :n], L[:n, n:], UM * model.C, UM * model.D)


@lru_cache(maxsize=4)
def identified_plane(params: AMBParams, seed: int = 3, n_id: int = 6000):
    """Per plane ``{"x": G, "y": G}``: the PBSID-opt order-8 model (p = f = 20) of the
    closed-loop records, continuous (rad/s), currents (A) -> gaps (um); cached."""
    from vibrogym.identification.excitation import fir_decimate
    from vibrogym.identification.pbsid import pbsid_opt

    U, Y, _, y_eq = closed_loop_records(params, n_id, seed=seed)
    out = {}
    for plane, (c, ax) in PLANES.items():
        u = fir_decimate(U[:, c, ax], DECIMATE)[40:]
        y = fir_decimate((Y - y_eq)[:, c, ax], DECIMATE)[40:]
        out[plane] = _continuous(pbsid_opt(u, y, 20, 20, order=8, dt=DECIMATE / FAST_HZ))
    return out


def reduce_model(G, order: int = 4):
    """Balanced truncation of ``G`` to ``order`` states (python-control ``balred``,
    ``method="truncate"``; unstable poles kept, the stable part reduced, Hsu & Hou 1991)."""
    import control

    return control.balred(G, order, method="truncate")


def _bending_rad_s(G) -> float:
    """Natural frequency (rad/s) of the least damped complex pole pair of ``G``."""
    p = np.linalg.eigvals(np.asarray(G.A))
    p = p[p.imag > 1.0]
    return float(np.abs(p[np.argmin(-p.real / np.abs(p))]))


@lru_cache(maxsize=8)
def design_identified_hinf(
    params: AMBParams,
    dt: float,
    kind: str = "reduced",
    bandwidth_rad_s: float = 30.0,
    max_sensitivity: float = 2.0,
    low_freq_error: float = 1e-3,
    margin: float = 1.1,
    seed: int = 3,
    reduced_order: int = 4,
):
    """Per-plane H-infinity designs on the identified models and the 4x4 discrete controller
    (gaps, m -> currents, A), like :func:`~vibrogym.baselines.amb.design_hinf` (cached).

    ``kind``: ``"full"`` (design on the order-8 identified model) or ``"reduced"`` (on its
    order-``reduced_order`` balanced truncation); weights see the module docstring.
    Returns ``dict(K, designs, weights, models={plane: G design model}, identified={plane:
    G_id}, bending_rad_s={plane: ...})``.
    """
    import control

    check_choice("kind", kind, ("full", "reduced"))
    ident = identified_plane(params, seed)
    Wp = performance_weight(max_sensitivity, bandwidth_rad_s, low_freq_error)
    delay = control.ss(control.tf(*control.pade(dt / 2, 2)))
    w = np.geomspace(1.0, np.pi / dt, 3000)
    out = {"designs": {}, "weights": {}, "models": {}, "identified": ident, "bending_rad_s": {}}
    blocks = {}
    for plane, G_id in ident.items():
        G = G_id if kind == "full" else reduce_model(G_id, reduced_order)
        truth = control.series(control.append(delay, delay), G_id)
        wb = _bending_rad_s(G_id)
        Wu = cover_error(additive_error(truth, G, w), w, wb, margin)
        d = mixed_sensitivity(G, Wp, Wu)
        Kd = d.discretize(dt, method="tustin", prewarp_rad_s=wb)  # um -> A
        blocks[plane] = control.ss(Kd.A, UM * Kd.B, Kd.C, UM * Kd.D, dt)  # m -> A
        out["designs"][plane], out["weights"][plane], out["models"][plane] = d, Wu, G
        out["bending_rad_s"][plane] = wb
    out["K"] = control.append(blocks["x"], blocks["y"])
    return out


def _builder(kind: str):
    def build(
        env,
        *,
        bandwidth_rad_s: float = 30.0,
        max_sensitivity: float = 2.0,
        low_freq_error: float = 1e-3,
        margin: float = 1.1,
        seed: int = 3,
        cancel_internal: bool = True,
    ):
        facts = _design(env)
        check_range("bandwidth_rad_s", bandwidth_rad_s, 0.1, 1e4, "rad/s")
        check_range("margin", margin, 1.0, 10.0)
        out = design_identified_hinf(
            facts.params,
            float(env.dt),
            kind,
            float(bandwidth_rad_s),
            float(max_sensitivity),
            float(low_freq_error),
            float(margin),
            int(seed),
        )
        name = "hinf_identified" + ("_reduced" if kind == "reduced" else "")
        ctrl = LinearController(out["K"], action_scale=env.action_scale, name=name)
        ctrl.design = out
        return _wrap(env, ctrl, cancel_internal)

    build.__doc__ = (
        f"H-infinity on the PBSID-identified model ({kind} order); see "
        ":func:`design_identified_hinf`. ``seed``: the identification experiment."
    )
    return build


register(
    "hinf_identified",
    "mixed-sensitivity H-infinity per plane on the full-order (8) "
    "PBSID-identified model (Balini et al. 2010), 2.5 kHz",
    env_ids=AMB,
)(_builder("full"))
register(
    "hinf_identified_reduced",
    "H-infinity per plane on the PBSID-identified model "
    "reduced to order 4 by balanced truncation, flexible part "
    "as additive uncertainty (Balini et al. 2010)",
    env_ids=AMB,
)(_builder("reduced"))
