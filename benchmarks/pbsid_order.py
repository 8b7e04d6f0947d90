"""Failure rate of the PBSID-opt order rules on closed-loop AMB data (issue 19).

For each excitation (PRBS low-passed at 800 Hz or white noise, added to the horizontal
currents with the rig PD on; 10 kHz, FIR-decimated by 6, 6 000 samples, 0.2 um sensor
noise) and seed, identify with ``rule="gap"`` (issue 4: largest n with s_n / s_(n+1) > 2)
and ``rule="stabilised"`` (default) at p = f = 20 and 12, and count how often each returns
the true order 8. Prints a Markdown table (docs/amb.md, "Order selection"). About 2 min.

    python benchmarks/pbsid_order.py [--seeds 8]
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from vibrogym.envs.amb import AMBSpindleCore
from vibrogym.identification.excitation import filtered_prbs, fir_decimate
from vibrogym.identification.pbsid import pbsid_opt

FAST_HZ, DECIMATE, N_ID = 10000.0, 6, 6000
EXCITATIONS = (
    ("PRBS 800 Hz", "prbs", 0.05),
    ("PRBS 800 Hz", "prbs", 0.02),
    ("white", "white", 0.03),
    ("white", "white", 0.1),
)


def closed_loop_data(seeds, kind: str, level: float):
    """Decimated (u, y) of the horizontal plane for each seed (one core copy per seed)."""
    n_fast = N_ID * DECIMATE + 240
    k = len(seeds)
    core = AMBSpindleCore(
        k,
        control_rate_hz=FAST_HZ,
        episode_length_s=10.0,
        sensor_noise_m=0.2e-6,
        scenario={"start_offset_std": 0.0},
    )
    core.reset_copies(np.arange(k), [np.random.default_rng(100 + s) for s in seeds], None)
    if kind == "prbs":
        w = np.stack(
            [filtered_prbs(n_fast, FAST_HZ, 800.0, level, n_channels=2, seed=s) for s in seeds],
            axis=1,
        )
    else:
        w = level * np.stack(
            [np.random.default_rng(200 + s).standard_normal((n_fast, 2)) for s in seeds], axis=1
        )
    y_eq = core.sim.s_eq[:6] @ core.sim.Ts.T
    U, Y = np.zeros((n_fast, k, 2)), np.zeros((n_fast, k, 2))
    action = np.zeros((k, 4))
    rng = np.random.default_rng(300)
    for i in range(n_fast):
        Y[i] = core.observe()[:, :2]
        action[:, :2] = w[i] / core.params.current_limit
        core.step(action, rng.standard_normal((k, 8)))
        U[i] = core.command[:, :2]
    return [
        (fir_decimate(U[:, j], DECIMATE)[40:], fir_decimate(Y[:, j] - y_eq[:2], DECIMATE)[40:])
        for j in range(k)
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds))
    print(
        "| excitation | level (A) | s8/s9 | p | gap rule: order 8 | gap rule picks "
        "| stabilised: order 8 | stabilised picks |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, kind, level in EXCITATIONS:
        data = closed_loop_data(seeds, kind, level)
        ratios = []
        for p in (20, 12):
            picks = {"gap": [], "stabilised": []}
            for u, y in data:
                for rule in picks:
                    m = pbsid_opt(u, y, p=p, f=p, dt=DECIMATE / FAST_HZ, rule=rule)
                    picks[rule].append(m.order)
                    if p == 20 and rule == "gap":
                        ratios.append(m.singular_values[7] / m.singular_values[8])
            n = len(seeds)
            fmt = lambda v: ", ".join(f"{o}: {c}" for o, c in sorted(Counter(v).items()))  # noqa: E731
            print(
                f"| {label} | {level} | {min(ratios):.2f}-{max(ratios):.2f} | {p} | "
                f"{picks['gap'].count(8)}/{n} | {fmt(picks['gap'])} | "
                f"{picks['stabilised'].count(8)}/{n} | {fmt(picks['stabilised'])} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
