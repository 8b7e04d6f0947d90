"""``vibrogym payload-experiment``: the inverted-L paper's varying-payload experiment.

Protocol (digest section 2, Kumar, Singh & Chandrawat sec. 6): controllers designed for a
2 g payload; at t = 0.5 s the payload becomes 10 g (scenario ``payload_change_10g``) or
20 g (``payload_change_20g``); tip impulses at 1.0 s and, after the first 512-sample
identification window, at 3.6 s. Compared: open loop, fixed LQG (2 g design), LVQ
classification switching with R = 512 and 256, and ALQG. All runs of a scenario use the
same seed (same sensor noise).

Reported per run (noise-free sensor signals, ``info["sensor_true"]``):

* ``ts1``, ``ts2``: 2 % settling time (s, :func:`vibrogym.evaluation.metrics.settling_time`)
  after the first impulse (record up to the second) and after the second (to the end);
  ``inf`` = did not settle (or diverged);
* ``A m<k> s<j>``: modal amplitude (dB re 1 V) of mode k at sensor j after the second
  impulse (:func:`~vibrogym.evaluation.metrics.modal_amplitude_db`, the paper's "modal
  amplitude" columns) at the new payload's natural frequencies (apparent at 200 Hz);
* ``att m<k> s<j>``: attenuation (dB) of mode k at sensor j after the second impulse,
  open loop over closed loop (:func:`~vibrogym.evaluation.metrics.modal_attenuation`) at the
  new payload's natural frequencies (apparent at 200 Hz);
* ``Vpk1``, ``Vpk2``: peak actuator voltages (V).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from vibrogym.commands._common import seed as seed_type
from vibrogym.errors import ParameterError

# The designs, plant and metrics (scipy) are imported where they are used, so that
# `vibrogym --help`, which builds every subcommand's parser, stays fast.

SCENARIO_NAMES = {10: "payload_change_10g", 20: "payload_change_20g"}


def reduced_grid():
    """A small grid for quick runs: 100/100 mm and 74/84 mm limbs, payloads 2-20 g."""
    from vibrogym.plants import inverted_l as plant

    return [(v, h, m) for v, h in ((0.100, 0.100), (0.074, 0.084))
            for m in plant.GRID_TIP_MASS_KG]


def fixed_lqg(env, table):
    """The non-adaptive LQG of the 2 g design, by the table's rule: the control weight is
    raised from ``rho0`` until its own 2 g simulation model's poles lie in the region."""
    from vibrogym.baselines.lvq_switching import antialias_filter, closed_loop_radii, design_class
    from vibrogym.plants import inverted_l as plant

    cfg = table.config
    nom = env.unwrapped.design_parameters()["nominal"]
    p = plant.InvertedLParams(vertical_length=nom.vertical_length,
                              horizontal_length=nom.horizontal_length, tip_mass=nom.tip_mass)
    design = plant.linear_model(p, cfg.design_modes)
    sim = [plant.linear_model(p, cfg.check_modes, static_correction=True,
                              antialias=antialias_filter(cfg)).discretize(cfg.dt)]
    freqs = plant.modal_analysis(p, 2).omega / (2 * np.pi)
    rho = cfg.rho0
    while True:
        ctrl = design_class(cfg, design, freqs, rho)
        if closed_loop_radii(ctrl, sim, [0])[0] <= cfg.region_radius or rho > cfg.rho_max:
            break
        rho *= cfg.rho_factor
    ctrl.name = "lqg_fixed_2g"
    return ctrl, rho


def _episode(env, ctrl, seed):
    from vibrogym.baselines.registry import physical

    obs, _ = env.reset(seed=seed)
    if ctrl is not None:
        ctrl = physical(env, ctrl)  # designed in volts: fed the measurement in volts
        ctrl.reset(seed)
    ys, us = [], []
    done = False
    while not done:
        a = np.zeros(2) if ctrl is None else ctrl.act(obs)
        obs, _, term, trunc, info = env.step(a)
        ys.append(info["sensor_true"])
        us.append(info["voltage"])
        done = term or trunc
    return np.asarray(ys, dtype=float), np.asarray(us, dtype=float)


def run_experiment(payloads=(10, 20), *, episode_length_s: float = 8.0, seed: int = 0,
                   windows=(512, 256), grid=None, cache=None, alqg: bool = True):
    """Run the experiment; returns (rows, table). Each row is a dict of the metrics."""
    import gymnasium as gym

    import vibrogym  # noqa: F401  (registers the envs)
    from vibrogym.baselines.alqg import ALQGController
    from vibrogym.baselines.lvq_switching import (LVQSwitchingController, build_table,
                                                  table_config_from_env)
    from vibrogym.envs.inverted_l import SCENARIOS
    from vibrogym.evaluation.metrics import modal_amplitude_db, modal_attenuation, settling_time
    from vibrogym.identification.spectral import apparent_frequency
    from vibrogym.plants import inverted_l as plant

    rows = []
    table = None
    for payload in payloads:
        if payload not in SCENARIO_NAMES:
            raise ParameterError(f"payload = {payload!r} g is not one of {sorted(SCENARIO_NAMES)}")
        name = SCENARIO_NAMES[payload]
        env = gym.make("vibrogym/InvertedL-v1", scenario=name, episode_length_s=episode_length_s)
        u = env.unwrapped
        fs = 1.0 / u.dt
        t_imp = sorted(ev["time"] for ev in SCENARIOS[name]["excitation"])
        if table is None:
            table = build_table(table_config_from_env(env, grid), cache=cache)
        fixed, rho = fixed_lqg(env, table)
        ctrls = [("open loop", None), (f"fixed LQG 2 g (rho {rho:g})", fixed)]
        for w in windows:
            c = LVQSwitchingController.from_env(env, window=w, grid=grid, cache=cache)
            ctrls.append((f"LVQ switching R={w}", c))
        if alqg:
            ctrls.append(("ALQG", ALQGController.from_env(env, rho=rho)))
        nom = u.design_parameters()["nominal"]
        f_new = apparent_frequency(plant.natural_frequencies(
            nom.vertical_length, nom.horizontal_length, payload / 1000.0, 2), fs)
        k2 = int(round(t_imp[-1] * fs))
        y_open = None
        for label, ctrl in ctrls:
            y, v = _episode(env, ctrl, seed)
            if y_open is None:
                y_open = y
            ok = bool(np.all(np.isfinite(y)))
            row = {"payload_g": payload, "controller": label,
                   "ts1": settling_time(y[:k2], fs, 0.02, t_imp[0]) if ok else math.inf,
                   "ts2": settling_time(y, fs, 0.02, t_imp[-1]) if ok else math.inf,
                   "Vpk1": float(np.abs(v[:, 0]).max()), "Vpk2": float(np.abs(v[:, 1]).max())}
            att = (modal_attenuation(y_open[k2:], y[k2:], fs, f_new) if ok
                   else np.full((2, 2), np.nan))
            amp = modal_amplitude_db(y[k2:], fs, f_new) if ok else np.full((2, 2), np.nan)
            for k in range(2):
                for j in range(2):
                    row[f"A m{k + 1} s{j + 1}"] = float(amp[k, j])
                    row[f"att m{k + 1} s{j + 1}"] = float(att[k, j])
            if ctrl is not None:
                info = ctrl.episode_info()
                row["info"] = {k: info[k] for k in ("switches", "class", "redesigns",
                                                    "redesign_failures", "adaptation_steps")
                               if k in info}
            rows.append(row)
        env.close()
    return rows, table


def format_rows(rows) -> str:
    cols = ["ts1", "ts2", "A m1 s1", "A m1 s2", "A m2 s1", "A m2 s2",
            "att m1 s1", "att m1 s2", "att m2 s1", "att m2 s2", "Vpk1", "Vpk2"]
    head = f"{'payload':>7} {'controller':30s} " + " ".join(f"{c:>9s}" for c in cols)
    lines = [head, "-" * len(head)]
    for r in rows:
        vals = " ".join(f"{r[c]:9.2f}" for c in cols)
        extra = f"  {r['info']}" if r.get("info") else ""
        lines.append(f"{r['payload_g']:>5d} g {r['controller']:30s} {vals}{extra}")
    return "\n".join(lines)


def add_parser(sub):
    p = sub.add_parser(
        "payload-experiment", help="inverted-L varying-payload experiment (LVQ switching, ALQG)",
        description="Open loop, fixed 2 g LQG, LVQ switching (R = 512, 256) and ALQG on the "
                    "payload_change_10g / _20g scenarios, in the paper's layout: settling "
                    "times (s), modal amplitude (dB re 1 V) and attenuation (dB) per mode "
                    "and sensor, peak voltages (V).")
    p.add_argument("--payloads", type=int, nargs="+", default=[10, 20], choices=[10, 20],
                   help="new payloads (g)")
    p.add_argument("--episode-length-s", type=float, default=8.0, help="episode length (s)")
    p.add_argument("--seed", type=seed_type, default=0, help="env seed (sensor noise)")
    p.add_argument("--windows", type=int, nargs="+", default=[512, 256],
                   help="LVQ identification windows R (samples)")
    p.add_argument("--grid", choices=["paper", "reduced"], default="paper",
                   help="offline grid: the paper's 160 systems or a 20-system subset")
    p.add_argument("--cache-dir", default=None,
                   help="offline-table cache (default $VIBROGYM_CACHE or ~/.cache/vibrogym)")
    p.add_argument("--alqg", action=argparse.BooleanOptionalAction, default=True,
                   help="run the ALQG (default: on; --no-alqg skips it)")
    return p


def run(args) -> int:
    grid = reduced_grid() if args.grid == "reduced" else None
    print(f"payload-experiment: seed {args.seed}, episode {args.episode_length_s:g} s, "
          f"grid {args.grid}")
    rows, table = run_experiment(args.payloads, episode_length_s=args.episode_length_s,
                                 seed=args.seed, windows=args.windows, grid=grid,
                                 cache=args.cache_dir, alqg=args.alqg)
    print(f"offline table: {table.n_classes} classes for {len(table.member_labels)} systems "
          f"(N tried {int(table.classes_tried[0])}..{int(table.classes_tried[-1])}), "
          f"{'loaded from cache' if table.loaded_from_cache else 'built'}")
    print(format_rows(rows))
    return 0
