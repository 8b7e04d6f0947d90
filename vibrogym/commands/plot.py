"""``vibrogym plot``: time response and spectrum of a stored job, open vs closed loop (PNG)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from vibrogym.commands._common import default_store, open_store, output_file, seed
from vibrogym.errors import ParameterError


def add_parser(sub):
    p = sub.add_parser(
        "plot",
        help="plot a stored job's response (PNG)",
        description="Plot the time response and spectrum of one job stored by "
        "`vibrogym bench --save-series`, against the open loop.",
    )
    p.add_argument(
        "--store",
        default=default_store("quick"),
        help="results database (default: %(default)s; `bench --task` writes "
        f"{default_store('tasks')})",
    )
    p.add_argument("--env", required=True)
    p.add_argument("--scenario", required=True)
    p.add_argument("--controller", required=True)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument(
        "--output",
        default=None,
        help="PNG to write (default: beside the store, "
        "<store dir>/plots/<env>_<scenario>_<controller>_s<seed>.png)",
    )
    return p


def default_output(args) -> Path:
    """``<store dir>/plots/<env>_<scenario>_<controller>_s<seed>.png`` (safe characters)."""
    parts = (args.env.split("/")[-1], args.scenario, args.controller, f"s{args.seed}")
    name = "_".join(re.sub(r"[^A-Za-z0-9.+-]+", "-", x) for x in parts)
    return Path(args.store).parent / "plots" / f"{name}.png"


def run(args) -> int:
    from vibrogym.envs.rendering import new_figure

    with open_store(args.store, must_exist=True, readonly=True) as store:
        stale = store.stale_keys()
        rows = [
            r
            for r in store.rows(env_id=args.env, scenario=args.scenario, controller=args.controller)
            if r.seed == args.seed and r.key not in stale
        ]
        if not rows:
            raise ParameterError(
                f"no finished job {args.env} / {args.scenario} / "
                f"{args.controller} / seed {args.seed} in {args.store}"
            )
        if not rows[0].has_series:
            raise ParameterError(
                "that job has no stored time series (run bench with --save-series)"
            )
        series = store.load_series(rows[0].key)
    output = output_file(args.output or default_output(args))
    y, fs = series["outputs"], float(series["fs"])
    t = np.arange(y.shape[0]) / fs
    fig = new_figure(900, 300 * y.shape[1])
    for j in range(y.shape[1]):
        ax = fig.add_subplot(y.shape[1], 2, 2 * j + 1)
        if "open_loop_outputs" in series:
            ax.plot(t, series["open_loop_outputs"][:, j], color="0.6", lw=0.8, label="open loop")
        ax.plot(t, y[:, j], color="tab:red", lw=0.8, label=args.controller)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"output {j + 1}")
        ax.legend(fontsize=8)
        ax = fig.add_subplot(y.shape[1], 2, 2 * j + 2)
        f = np.fft.rfftfreq(y.shape[0], 1 / fs)
        if "open_loop_outputs" in series:
            ax.semilogy(
                f,
                np.abs(np.fft.rfft(series["open_loop_outputs"][:, j])) + 1e-30,
                color="0.6",
                lw=0.8,
            )
        ax.semilogy(f, np.abs(np.fft.rfft(y[:, j])) + 1e-30, color="tab:red", lw=0.8)
        for fk in series.get("mode_freqs_hz", []):
            ax.axvline(fk, color="k", ls=":", lw=0.8)
        ax.set_xlabel("frequency (Hz)")
    fig.tight_layout()
    fig.savefig(output)
    print(f"wrote {output}")
    return 0
