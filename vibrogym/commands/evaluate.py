"""``vibrogym evaluate``: score one controller (baseline name or saved agent) on seeded episodes."""

from __future__ import annotations

import math
from pathlib import Path

from vibrogym.commands._common import check_env_id, parse_options
from vibrogym.errors import ParameterError


def add_parser(sub):
    p = sub.add_parser("evaluate", help="score a baseline or saved agent on seeded episodes",
                       description="Play a controller through seeded episodes of one env and "
                                   "scenario and print the benchmark metrics per seed.")
    p.add_argument("--env", required=True, help="env id, e.g. vibrogym/InvertedL-v0")
    p.add_argument("--controller", required=True,
                   help="baseline name (see `vibrogym list`) or a saved agent directory")
    p.add_argument("--scenario", default=None, help="named scenario of the env (default: its default)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--episode-length-s", type=float, default=None)
    p.add_argument("--option", action="append", metavar="KEY=VALUE",
                   help="baseline design option, e.g. --option control_weight_scale=10 (repeatable)")
    p.add_argument("--trust-agent", action="store_true",
                   help="allow a legacy agent (pickled SB3 model.zip): loading it runs its code")
    return p


def run(args) -> int:
    from vibrogym.evaluation.runner import run_job
    from vibrogym.evaluation.suites import ControllerSpec, Job

    env_id = check_env_id(args.env)
    options = parse_options(args.option)
    if Path(args.controller).is_dir():
        from vibrogym.agents.saved_agent import SavedAgent

        SavedAgent.load(args.controller)  # refuses anything that is not a saved agent
        if options:
            raise ParameterError(f"--option {sorted(options)} applies to baselines; a saved "
                                 f"agent takes no design options")
        spec = ControllerSpec(label=Path(args.controller).name, agent=str(Path(args.controller).resolve()))
    else:
        spec = ControllerSpec(label=args.controller, baseline=args.controller, options=options)
    shown = ("return", "lq_cost", "settling_time_s", "u_peak", "u_saturated_fraction")
    print(f"{env_id} / {args.scenario or 'default'} / {spec.label}")
    print("seed  " + "  ".join(f"{k:>20s}" for k in shown) + "  attenuation (dB, mode/sensor)")
    for seed in args.seeds:
        job = Job(suite="evaluate", env_id=env_id, scenario=args.scenario or "default",
                  controller=spec.label, seed=seed,
                  scenario_options={"name": args.scenario} if args.scenario else {},
                  controller_spec=spec, episode_length_s=args.episode_length_s)
        metrics, _, _ = run_job(job, trust_agents=args.trust_agent)
        cells = []
        for k in shown:
            v = metrics.get(k, math.nan)
            cells.append(f"{'did not settle':>20s}" if k == "settling_time_s" and math.isinf(v)
                         else f"{v:20.4g}")
        att = {k.replace("_attenuation_db_", "/"): round(v, 1) for k, v in metrics.items()
               if "_attenuation_db_" in k}
        print(f"{seed:<4d}  " + "  ".join(cells) + f"  {att}")
    return 0
