"""``vibrogym payload-experiment``: the inverted-L paper's varying-payload experiment.

Protocol (digest section 2, Kumar, Singh & Chandrawat sec. 6): controllers designed for a
2 g payload; at t = 0.5 s the payload becomes 10 g (scenario ``payload_change_10g``) or
20 g (``payload_change_20g``); tip impulses at 1.0 s and, after the first 512-sample
identification window, at 3.6 s. Compared: open loop, fixed LQG (2 g design), the LQG
designed on the true new payload (weight ``rho0``, and its own step-3 region weight: a
reference that knows the change), LVQ classification switching with R = 512 and 256, and
ALQG. All runs of a scenario use the same seed (same sensor noise); several seeds give the
ordering counts of :func:`ordering_counts`. Realism options (issue 28, docs/adaptive.md):
sensor noise, impulse scale, ALQG order / forgetting / dead zone; LVQ region options.

Reported per run (noise-free sensor signals, ``info["sensor_true"]``):

* ``ts1``, ``ts2``: 2 % settling time (s, :func:`vibrogym.scoring.metrics.settling_time`)
  after the first impulse (record up to the second) and after the second (to the end);
  ``inf`` = did not settle (or diverged);
* ``A m<k> s<j>``: modal amplitude (dB re 1 V) of mode k at sensor j after the second
  impulse (:func:`~vibrogym.scoring.metrics.modal_amplitude_db`, the paper's "modal
  amplitude" columns) at the new payload's natural frequencies (apparent at 200 Hz);
* ``att m<k> s<j>``: attenuation (dB) of mode k at sensor j after the second impulse,
  open loop over closed loop (:func:`~vibrogym.scoring.metrics.modal_attenuation`) at the
  new payload's natural frequencies (apparent at 200 Hz);
* ``Vpk1``, ``Vpk2``: peak actuator voltages (V).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from vibrogym.commands._common import seed as seed_type
from vibrogym.errors import ParameterError, check_range

# The designs, plant and metrics (scipy) are imported where they are used, so that
# `vibrogym --help`, which builds every subcommand's parser, stays fast.

SCENARIO_NAMES = {10: "payload_change_10g", 20: "payload_change_20g"}


def reduced_grid():
    """A small grid for quick runs: 100/100 mm and 74/84 mm limbs, payloads 2-20 g."""
    from vibrogym.plants import inverted_l as plant

    return [(v, h, m) for v, h in ((0.100, 0.100), (0.074, 0.084)) for m in plant.GRID_TIP_MASS_KG]


def fixed_lqg(env, table, tip_mass: float | None = None, *, reweight: bool = False):
    """LQG of one configuration (the env's nominal limbs, ``tip_mass`` kg, default the
    nominal 2 g): the non-adaptive controller, or with the true payload a reference that
    knows the change. ``reweight``: its weight by the table's step-3 rule on its own
    simulation model (:func:`~vibrogym.baselines.lvq_switching.region_weight`); else
    ``rho0``. For the nominal both give ``rho0`` (the default region is its own).
    Returns ``(controller, rho)``."""
    from vibrogym.baselines.lvq_switching import design_class, member_models, region_weight
    from vibrogym.baselines.pole_region import PoleRegion

    cfg = table.config
    nom = env.unwrapped.design_parameters()["nominal"]
    mass = nom.tip_mass if tip_mass is None else float(tip_mass)
    _, freqs, sim, design = member_models(cfg, nom.vertical_length, nom.horizontal_length, mass)
    if reweight:
        region = PoleRegion(*(float(v) for v in table.region))
        rho, ctrl = region_weight(cfg, region, design, freqs, [sim], [0])
    else:
        rho, ctrl = cfg.rho0, design_class(cfg, design, freqs, cfg.rho0)
    ctrl.name = f"lqg_{1000 * mass:g}g"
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


def scenario_dict(payload: int, impulse_scale: float = 1.0) -> dict:
    """The scenario of a payload (g) with both tip impulses scaled by ``impulse_scale``
    (1 = the paper's protocol, 1e-3 N s each)."""
    from vibrogym.envs.inverted_l import SCENARIOS

    if payload not in SCENARIO_NAMES:
        raise ParameterError(f"payload = {payload!r} g is not one of {sorted(SCENARIO_NAMES)}")
    check_range("impulse_scale", impulse_scale, 1e-3, 50.0)
    sc = dict(SCENARIOS[SCENARIO_NAMES[payload]])
    sc["excitation"] = [
        dict(ev, amplitude=ev["amplitude"] * impulse_scale) for ev in sc["excitation"]
    ]
    return sc


def run_experiment(
    payloads=(10, 20),
    *,
    episode_length_s: float = 8.0,
    seed: int = 0,
    windows=(512, 256),
    grid=None,
    cache=None,
    alqg: bool = True,
    true_payload: bool = True,
    sensor_noise_v: float | None = None,
    impulse_scale: float = 1.0,
    alqg_options: dict | None = None,
    table_overrides: dict | None = None,
):
    """Run the experiment; returns (rows, table). Each row is a dict of the metrics.

    Realism options: ``sensor_noise_v`` (V, the env's ``sensor_noise_std``; default the
    env's 0.02 V), ``impulse_scale`` (both impulses; the ALQG's dead zone is 0.1 V, so a
    smaller impulse puts more of the response inside it), ``alqg_options`` (keyword
    arguments of :meth:`ALQGController.from_env`: ``order``, ``forgetting``,
    ``dead_zone``, ...). ``true_payload``: add the LQG designed on the new payload, with
    ``rho0`` and with its own region weight (a reference that knows the change).
    ``table_overrides``: :class:`~vibrogym.baselines.lvq_switching.TableConfig` fields.
    """
    import gymnasium as gym

    import vibrogym  # noqa: F401  (registers the envs)
    from vibrogym.baselines.alqg import ALQGController
    from vibrogym.baselines.lvq_switching import (
        LVQSwitchingController,
        build_table,
        table_config_from_env,
    )
    from vibrogym.envs import catalog
    from vibrogym.envs.adapters import CoreEnv
    from vibrogym.identification.spectral import apparent_frequency
    from vibrogym.plants import inverted_l as plant
    from vibrogym.scoring.metrics import modal_amplitude_db, modal_attenuation, settling_time

    rows = []
    table = None
    env_kw: dict[str, Any] = (
        {} if sensor_noise_v is None else {"sensor_noise_std": float(sensor_noise_v)}
    )
    for payload in payloads:
        sc = scenario_dict(payload, impulse_scale)
        env = gym.make(
            catalog.id_of("InvertedL"), scenario=sc, episode_length_s=episode_length_s, **env_kw
        )
        u = env.unwrapped
        if not isinstance(u, CoreEnv):
            raise ParameterError(f"{catalog.id_of('InvertedL')} is not a vibrogym CoreEnv")
        fs = 1.0 / u.dt
        t_imp = sorted(ev["time"] for ev in sc["excitation"])
        cfg = table_config_from_env(env, grid, **(table_overrides or {}))
        if table is None:
            table = build_table(cfg, cache=cache)
        fixed, rho = fixed_lqg(env, table)
        ctrls = [("open loop", None), (f"fixed LQG 2 g (rho {rho:.3g})", fixed)]
        if true_payload:
            for rw in (False, True):
                c, r = fixed_lqg(env, table, payload / 1000.0, reweight=rw)
                ctrls.append((f"LQG true {payload} g (rho {r:.3g})", c))
        for w in windows:
            c = LVQSwitchingController.from_env(
                env, window=w, grid=grid, cache=cache, table_overrides=table_overrides
            )
            ctrls.append((f"LVQ switching R={w}", c))
        if alqg:
            ctrls.append(("ALQG", ALQGController.from_env(env, rho=rho, **(alqg_options or {}))))
        nom = u.design_parameters()["nominal"]
        f_new = apparent_frequency(
            plant.natural_frequencies(
                nom.vertical_length, nom.horizontal_length, payload / 1000.0, 2
            ),
            fs,
        )
        k2 = int(round(t_imp[-1] * fs))
        y_open = None
        for label, ctrl in ctrls:
            y, v = _episode(env, ctrl, seed)
            if y_open is None:
                y_open = y
            ok = bool(np.all(np.isfinite(y)))
            row = {
                "payload_g": payload,
                "controller": label,
                "seed": seed,
                "ts1": settling_time(y[:k2], fs, 0.02, t_imp[0]) if ok else math.inf,
                "ts2": settling_time(y, fs, 0.02, t_imp[-1]) if ok else math.inf,
                "Vpk1": float(np.abs(v[:, 0]).max()),
                "Vpk2": float(np.abs(v[:, 1]).max()),
            }
            att = (
                modal_attenuation(y_open[k2:], y[k2:], fs, f_new) if ok else np.full((2, 2), np.nan)
            )
            amp = modal_amplitude_db(y[k2:], fs, f_new) if ok else np.full((2, 2), np.nan)
            for k in range(2):
                for j in range(2):
                    row[f"A m{k + 1} s{j + 1}"] = float(amp[k, j])
                    row[f"att m{k + 1} s{j + 1}"] = float(att[k, j])
            if ctrl is not None:
                info = ctrl.episode_info()
                row["info"] = {
                    k: info[k]
                    for k in (
                        "switches",
                        "class",
                        "redesigns",
                        "redesign_failures",
                        "adaptation_steps",
                    )
                    if k in info
                }
            rows.append(row)
        env.close()
    return rows, table


def ordering_counts(rows, key: str = "ts2", labels=("LVQ switching R=512", "ALQG", "fixed LQG")):
    """How often each ordering (best first, by ``key``; smaller is better) of the controllers
    whose label starts with one of ``labels`` occurs over the (payload, seed) cases of
    ``rows``. Ties keep the order of ``labels``. Returns ``{"A < B < C": count}``."""
    cases: dict = {}
    for r in rows:
        for lab in labels:
            if r["controller"].startswith(lab):
                cases.setdefault((r["payload_g"], r.get("seed")), {})[lab] = r[key]
    counts: dict[str, int] = {}
    for vals in cases.values():
        if len(vals) != len(labels):
            continue
        order = " < ".join(sorted(labels, key=lambda lab: (vals[lab], labels.index(lab))))
        counts[order] = counts.get(order, 0) + 1
    return counts


def format_rows(rows) -> str:
    cols = [
        "ts1",
        "ts2",
        "A m1 s1",
        "A m1 s2",
        "A m2 s1",
        "A m2 s2",
        "att m1 s1",
        "att m1 s2",
        "att m2 s1",
        "att m2 s2",
        "Vpk1",
        "Vpk2",
    ]
    head = f"{'payload':>7} {'controller':30s} " + " ".join(f"{c:>9s}" for c in cols)
    lines = [head, "-" * len(head)]
    for r in rows:
        vals = " ".join(f"{r[c]:9.2f}" for c in cols)
        extra = f"  {r['info']}" if r.get("info") else ""
        lines.append(f"{r['payload_g']:>5d} g {r['controller']:30s} {vals}{extra}")
    return "\n".join(lines)


def add_parser(sub):
    p = sub.add_parser(
        "payload-experiment",
        help="inverted-L varying-payload experiment (LVQ switching, ALQG)",
        description="Open loop, fixed 2 g LQG, LVQ switching (R = 512, 256) and ALQG on the "
        "payload_change_10g / _20g scenarios, in the paper's layout: settling "
        "times (s), modal amplitude (dB re 1 V) and attenuation (dB) per mode "
        "and sensor, peak voltages (V).",
    )
    p.add_argument(
        "--payloads",
        type=int,
        nargs="+",
        default=[10, 20],
        choices=[10, 20],
        help="new payloads (g)",
    )
    p.add_argument("--episode-length-s", type=float, default=8.0, help="episode length (s)")
    p.add_argument(
        "--seed",
        type=seed_type,
        nargs="+",
        default=[0],
        help="env seeds (sensor noise); several: one run each, then the ordering "
        "counts of LVQ R=512 / ALQG / fixed LQG by ts2",
    )
    p.add_argument(
        "--windows",
        type=int,
        nargs="+",
        default=[512, 256],
        help="LVQ identification windows R (samples)",
    )
    p.add_argument(
        "--grid",
        choices=["paper", "reduced"],
        default="paper",
        help="offline grid: the paper's 160 systems or a 20-system subset",
    )
    p.add_argument(
        "--cache-dir",
        default=None,
        help="offline-table cache (default $VIBROGYM_CACHE or ~/.cache/vibrogym)",
    )
    p.add_argument(
        "--alqg",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="run the ALQG (default: on; --no-alqg skips it)",
    )
    p.add_argument(
        "--true-payload",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="add the LQG designed on the true new payload (rho0 and region weight)",
    )
    p.add_argument(
        "--reweight",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="LVQ table step 3: per-class weight into the common pole region "
        "(--no-reweight: every class keeps rho0, table v2's behaviour)",
    )
    p.add_argument(
        "--region-decay-rate",
        type=float,
        default=None,
        help="LVQ region: minimum closed-loop decay rate (1/s; default: the "
        "nominal 2 g design's own)",
    )
    p.add_argument(
        "--region-damping",
        type=float,
        default=0.0,
        help="LVQ region: minimum closed-loop damping ratio (default 0: off)",
    )
    p.add_argument(
        "--sensor-noise-v",
        type=float,
        default=None,
        help="sensor noise std (V; default the env's 0.02 V)",
    )
    p.add_argument(
        "--impulse-scale",
        type=float,
        default=1.0,
        help="factor on both tip impulses (1 = 1e-3 N s)",
    )
    p.add_argument("--alqg-order", type=int, default=None, help="ALQG ARX order (default 4)")
    p.add_argument(
        "--alqg-forgetting",
        type=float,
        default=None,
        help="ALQG RLS forgetting factor (default 0.98)",
    )
    p.add_argument(
        "--alqg-dead-zone", type=float, default=None, help="ALQG dead zone delta (V; default 0.1)"
    )
    return p


def run(args) -> int:
    grid = reduced_grid() if args.grid == "reduced" else None
    alqg_options = {
        k: v
        for k, v in (
            ("order", args.alqg_order),
            ("forgetting", args.alqg_forgetting),
            ("dead_zone", args.alqg_dead_zone),
        )
        if v is not None
    }
    overrides = {
        "reweight": args.reweight,
        "region_decay_rate": args.region_decay_rate,
        "region_damping": args.region_damping,
    }
    seeds = args.seed
    print(
        f"payload-experiment: seeds {' '.join(map(str, seeds))}, episode "
        f"{args.episode_length_s:g} s, grid {args.grid}, sensor noise "
        f"{'env default' if args.sensor_noise_v is None else f'{args.sensor_noise_v:g} V'}, "
        f"impulse x{args.impulse_scale:g}, ALQG {alqg_options or 'defaults'}"
    )
    all_rows = []
    for sd in seeds:
        rows, table = run_experiment(
            args.payloads,
            episode_length_s=args.episode_length_s,
            seed=sd,
            windows=args.windows,
            grid=grid,
            cache=args.cache_dir,
            alqg=args.alqg,
            true_payload=args.true_payload,
            sensor_noise_v=args.sensor_noise_v,
            impulse_scale=args.impulse_scale,
            alqg_options=alqg_options,
            table_overrides=overrides,
        )
        if sd == seeds[0]:
            print(
                f"offline table: {table.n_classes} classes for {len(table.member_labels)} "
                f"systems (N tried {int(table.classes_tried[0])}..{int(table.classes_tried[-1])}), "
                f"{'loaded from cache' if table.loaded_from_cache else 'built'}; region: decay "
                f">= {table.region[0]:.3g} 1/s, damping >= {table.region[1]:.3g}; class "
                f"weights rho {table.rho.min():.3g}..{table.rho.max():.3g} "
                f"({len(np.unique(np.round(table.rho, 9)))} distinct)"
            )
        print(f"seed {sd}")
        print(format_rows(rows))
        all_rows += rows
    if len(seeds) > 1 and args.alqg and 512 in args.windows:
        print("orderings by ts2 (best first) over payloads x seeds:")
        for order, n in sorted(ordering_counts(all_rows).items(), key=lambda t: -t[1]):
            print(f"  {order}: {n}")
    return 0
