"""``vibrogym beam-study``: the thesis' beam LQG study (ch. 5.3.2).

LQG on each reduced model (Method 1, Method 2, subspace) with R2 in {1, 0.1, 0.01},
evaluated on the reference model in the frequency domain (attenuation of the first three
strain and tip-deflection peaks, robust-stability test max |T Delta|) and in time on the
simulation model (the env). The cost is the thesis's strain (``--cost-output strain``, the
default here) or the env's default tip deflection. Prints the reference responses' shape
first. See :mod:`vibrogym.evaluation.beam_study`.
"""

from __future__ import annotations

from vibrogym.commands._common import seed
from vibrogym.errors import check_range


def add_parser(sub):
    p = sub.add_parser(
        "beam-study",
        help="beam LQG study of the thesis: reduced models x R2",
        description="LQG on each reduced beam model (method1, method2, subspace) with "
        "R2 in {1, 0.1, 0.01} (units of the env's design sensor variance, "
        "(10 microstrain)^2): attenuation (dB) of the first three strain and "
        "tip peaks and max |T Delta| on the reference model, and an env rollout "
        "on the simulation model.",
    )
    p.add_argument(
        "--models",
        nargs="+",
        default=["method1", "method2", "subspace"],
        choices=["method1", "method2", "subspace"],
        help="reduced models",
    )
    p.add_argument(
        "--r2",
        type=float,
        nargs="+",
        default=[1.0, 0.1, 0.01],
        help="measurement-noise intensities R2 (units of (10 microstrain)^2)",
    )
    p.add_argument(
        "--cost-output",
        choices=["strain", "tip"],
        default="strain",
        help="output the LQG cost weighs: strain (thesis eq. 5.23, default) or "
        "tip deflection (the env's default reward)",
    )
    p.add_argument("--seed", type=seed, default=0, help="env seed (sensor noise)")
    p.add_argument("--episode-length-s", type=float, default=5.0, help="episode length (s)")
    p.add_argument(
        "--n-freq",
        type=int,
        default=1500,
        help="log-spaced frequencies from 1 rad/s to Nyquist (plus peak bands)",
    )
    p.add_argument("--markdown", action="store_true", help="print a Markdown table")
    return p


def run(args) -> int:
    from vibrogym.evaluation.beam_study import (
        format_plant_summary,
        format_table,
        plant_summary,
        run_study,
    )

    for r2 in args.r2:
        check_range("--r2", r2, 1e-9, 1e9, "(10 microstrain)^2")
    check_range("--n-freq", args.n_freq, 50, 100000)
    print(
        f"beam-study: seed {args.seed}, episode {args.episode_length_s:g} s, "
        f"models {' '.join(args.models)}, R2 {' '.join(f'{r:g}' for r in args.r2)}, "
        f"cost {args.cost_output}"
    )
    print(format_plant_summary(plant_summary()))
    rows, open_row = run_study(
        args.models,
        args.r2,
        cost_output=args.cost_output,
        seed=args.seed,
        episode_length_s=args.episode_length_s,
        n_freq=args.n_freq,
    )
    print(format_table(rows, open_row, markdown=args.markdown))
    return 0
