"""AMB baselines against the rig's PD, scored as the leaderboard scores them (issue 19).

Per scenario (unbalance 2e-6 kg m at 3000 / 6000 / 9000 rpm, the 1 N force step) and
controller: the LQ cost over the cost of the env's default internal PD alone (the suite's
``open_loop`` row on the AMB), the worst bending-mode attenuation (dB, spectral peak within
10 % of 500 Hz, rig PD over controller: positive = less bending than the PD) and the
settling time (``vibrogym.scoring.episode.score_episode``); mean (and worst) over seeds,
1 s episodes. Prints a Markdown table (docs/baselines.md, AMB). Several minutes.

    python benchmarks/amb_unbalance.py [--seeds 5] [--controllers pid,hinf,...]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import vibrogym
from vibrogym import baselines
from vibrogym.scoring.episode import score_episode

ENV_ID = "vibrogym/AMBSpindle-v1"
SCENARIOS = {
    "3000 rpm": {"name": "unbalance", "speed_rpm": 3000.0},
    "6000 rpm": {"name": "unbalance", "speed_rpm": 6000.0},
    "9000 rpm": {"name": "unbalance", "speed_rpm": 9000.0},
    "force_step": {"name": "force_step"},
}
CONTROLLERS = (
    "pid",
    "hinf",
    "hammerstein_inverse",
    "hammerstein_integrating",
    "lqg_amb",
    "pd_unbalance",
    "hinf_unbalance",
    "lqg_unbalance",
)


def _play(name, options, seed, length):
    env = gym.make(ENV_ID, scenario=options, episode_length_s=length)
    return env, vibrogym.rollout(env, baselines.make(name, env), seed=seed)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--length", type=float, default=1.0)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    args = ap.parse_args(argv)
    print(
        "| scenario | controller | cost / rig PD (worst) | bending dB vs rig PD (worst) "
        "| settling (s) |"
    )
    print("|---|---|---|---|---|")
    for label, options in SCENARIOS.items():
        refs = [_play("open_loop", options, s, args.length) for s in range(args.seeds)]
        ts = [score_episode(ep, env)["settling_time_s"] for env, ep in refs]
        print(f"| {label} | rig PD (open_loop) | 1 | 0 | {np.mean(ts):.4f} |", flush=True)
        for name in args.controllers.split(","):
            ratio, att, settle = [], [], []
            for seed, (_, ref) in enumerate(refs):
                env, ep = _play(name, options, seed, args.length)
                y_ref = ref.infos["gap_true"]
                same = y_ref.shape == ep.infos["gap_true"].shape
                m = score_episode(ep, env, y_ref if same else None)
                ratio.append(ep.episode_return / ref.episode_return)
                att.append(
                    min([v for k, v in m.items() if k.startswith("mode1_attenuation")] or [np.nan])
                )
                settle.append(m["settling_time_s"])
            print(
                f"| {label} | {name} | {np.mean(ratio):.3f} ({np.max(ratio):.3f}) | "
                f"{np.mean(att):+.2f} ({np.min(att):+.2f}) | {np.mean(settle):.4f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
