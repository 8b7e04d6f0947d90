"""``vibrogym list``: registered envs with their named scenarios, baselines, suites."""

from __future__ import annotations

import importlib


def add_parser(sub):
    return sub.add_parser("list", help="list envs, scenarios, baselines, suites and tasks",
                          description="List the registered envs (with their named scenarios), "
                                      "the baselines that apply to each, and the suites.")


def run(args) -> int:
    import vibrogym  # noqa: F401  (registers the envs)
    from vibrogym import baselines
    from vibrogym.envs import ENV_IDS
    from vibrogym.evaluation.suites import available_suites
    from vibrogym.tasks import available_tasks, load_task

    print("envs:")
    for env_id, (entry, _) in ENV_IDS.items():
        module = importlib.import_module(entry.split(":")[0])
        print(f"  {env_id}")
        print(f"    scenarios: {', '.join(sorted(getattr(module, 'SCENARIOS', {})))}")
        print(f"    baselines: {', '.join(baselines.available(env_id))}")
    print("baselines:")
    for name, spec in baselines.describe().items():
        print(f"  {name:24s} {spec.description}")
    print(f"suites: {', '.join(available_suites())}")
    print("tasks (`vibrogym bench --task NAME`):")
    for name in available_tasks():
        task = load_task(name)
        print(f"  {task.suite_name:24s} {task.description}")
    return 0
