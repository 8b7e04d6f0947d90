"""``vibrogym list``: registered envs with their named scenarios, baselines with their
options, suites."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("list", help="list envs, scenarios, baselines (with options), suites and tasks",
                       description="List the registered envs (with their named scenarios, the "
                                   "suites' scenarios and their design-model options), the "
                                   "baselines that apply to each with their options and "
                                   "defaults, and the suites.")
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE",
                   help="import MODULE first, to list its controllers too (repeatable)")
    return p


def _defaults(options: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in options.items()) or "none"


def run(args) -> int:
    import gymnasium as gym

    import vibrogym  # noqa: F401  (registers the envs)
    from vibrogym import baselines
    from vibrogym.baselines.registry import DESIGN_MODEL
    from vibrogym.commands._common import env_scenarios
    from vibrogym.envs import ENV_IDS
    from vibrogym.evaluation.suites import available_suites, load_suite
    from vibrogym.tasks import available_tasks, load_task

    for module in args.plugin:
        baselines.load_plugin(module)
    suites = [load_suite(name, env_ids=None) for name in available_suites()]
    print("envs:")
    for env_id in ENV_IDS:
        with gym.make(env_id) as env:
            design = env.unwrapped.design_options()
        print(f"  {env_id}")
        print(f"    scenarios: {', '.join(env_scenarios(env_id))} (--scenario NAME)")
        for suite in suites:
            names = [sc.name for e in suite.entries if e.env_id == env_id for sc in e.scenarios]
            if names:
                print(f"    suite {suite.name}: {', '.join(names)} (--scenario {suite.name}:NAME)")
        print(f"    baselines: {', '.join(baselines.available(env_id))}")
        print(f"    design-model options (env.design_model): {_defaults(design)}")
    print("baselines (--option KEY=VALUE):")
    for name, spec in baselines.describe().items():
        print(f"  {name:24s} {spec.description}")
        opts = baselines.option_defaults(name)
        shown = "not declared (see its docstring)" if opts is None else _defaults(opts)
        if DESIGN_MODEL in spec.forwards:
            shown += "; plus the env's design-model options"
        print(f"  {'':24s} options: {shown}")
    print(f"suites: {', '.join(s.name for s in suites)}")
    print("tasks (`vibrogym bench --task NAME`):")
    for name in available_tasks():
        task = load_task(name)
        print(f"  {task.suite_name:24s} {task.description}")
    return 0
