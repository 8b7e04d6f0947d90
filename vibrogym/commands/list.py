"""``vibrogym list``: registered envs with their named scenarios, baselines with their
options, suites and tasks; ``vibrogym list agents``: the bundled reference agents."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser(
        "list",
        help="list envs, scenarios, baselines (with options), suites and tasks",
        description="List the registered envs (with their named scenarios, the "
        "suites' scenarios and their design-model options), the "
        "baselines that apply to each with their options and "
        "defaults, and the suites.",
    )
    p.add_argument(
        "what",
        nargs="?",
        choices=["all", "agents"],
        default="all",
        help="agents: the bundled reference agents (vibrogym/reference_agents/) "
        "with task, family, algorithm, budget, seed and validation score; "
        "all (default): envs, baselines, suites and tasks",
    )
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first, to list its controllers too (repeatable)",
    )
    return p


#: Columns of ``vibrogym list agents``.
AGENT_COLUMNS = ("agent", "task", "family", "algo", "budget", "seed", "validation score")


def agent_rows(root=None) -> list[tuple]:
    """One row per agent directory under ``root`` (default: the bundled
    ``vibrogym/reference_agents``), by :data:`AGENT_COLUMNS`: its directory name, the task it
    was trained on (``agent.json["evaluation"]["task"]``, ``-`` for none), family (its
    ``name``, else the algorithm), algorithm, budget (env steps trained), training seed and
    the validation score it was selected by (the mean primary score over the task's
    validation runs; ``-`` without one). Reads ``agent.json`` only (nothing is unpickled)."""
    from vibrogym.agents.saved_agent import SavedAgent, is_agent_dir
    from vibrogym.tasks.jobs import REFERENCE_AGENTS

    root = REFERENCE_AGENTS if root is None else root
    rows = []
    for d in sorted(p for p in root.iterdir() if is_agent_dir(p)):
        meta = SavedAgent.load(d).metadata
        score = (meta.get("metrics") or {}).get("validation_score")
        rows.append(
            (
                d.name,
                (meta.get("evaluation") or {}).get("task") or "-",
                meta.get("name") or meta["algo"],
                meta["algo"],
                f"{meta.get('num_timesteps', '-')}",
                f"{meta.get('seed', '-')}",
                "-" if score is None else f"{score:.4g}",
            )
        )
    return rows


def _list_agents() -> int:
    rows = agent_rows()
    widths = [max(len(str(c)) for c in col) for col in zip(AGENT_COLUMNS, *rows)]
    for row in (AGENT_COLUMNS, *rows):
        print("  ".join(f"{c:<{w}}" for c, w in zip(row, widths)).rstrip())
    print(
        f"{len(rows)} bundled agents (play one: vibrogym evaluate --task TASK --agent "
        f"reference_agents/AGENT)"
    )
    return 0


def _defaults(options: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in options.items()) or "none"


def _origin(spec) -> str:
    """`` [plugin NAME VERSION ...]`` for a plugin's controller (and whether the boards'
    ``"*"`` plays it), empty for a built-in baseline."""
    from vibrogym.baselines.registry import on_boards

    if spec.origin == "builtin":
        return ""
    p = spec.plugin or {}
    where = (
        "joins the boards' '*'"
        if on_boards(spec)
        else "installed: joins a board only with --plugin MODULE or --controller NAME"
    )
    return f" [plugin {p.get('name', spec.module)} {p.get('version', '?')}; {where}]"


def run(args) -> int:
    if args.what == "agents":
        return _list_agents()
    import gymnasium as gym

    import vibrogym  # noqa: F401  (registers the envs)
    from vibrogym import baselines
    from vibrogym.baselines.registry import DESIGN_MODEL, DESIGN_PRIOR
    from vibrogym.commands._common import env_scenarios
    from vibrogym.envs import ENV_IDS
    from vibrogym.envs.adapters import CoreEnv
    from vibrogym.evaluation.suites import available_suites, load_suite
    from vibrogym.tasks import available_tasks, load_task

    for module in args.plugin:
        baselines.load_plugin(module)
    suites = [load_suite(name, env_ids=None) for name in available_suites()]
    print("envs:")
    for env_id in ENV_IDS:
        with gym.make(env_id) as env:
            if not isinstance(env.unwrapped, CoreEnv):
                raise TypeError(f"{env_id} is not a vibrogym CoreEnv (no design interface)")
            design = env.unwrapped.design_options()
        print(f"  {env_id}")
        print(f"    scenarios: {', '.join(env_scenarios(env_id))} (--scenario NAME)")
        for suite in suites:
            names = [sc.name for e in suite.entries if e.env_id == env_id for sc in e.scenarios]
            if names:
                print(f"    suite {suite.name}: {', '.join(names)} (--scenario {suite.name}:NAME)")
        print(f"    baselines: {', '.join(baselines.available(env_id, installed=True))}")
        print(f"    design-model options (env.design_model): {_defaults(design)}")
    print("baselines (--option KEY=VALUE):")
    for name, spec in baselines.describe().items():
        print(f"  {name:24s} {spec.description}{_origin(spec)}")
        opts = baselines.option_defaults(name)
        shown = "not declared (see its docstring)" if opts is None else _defaults(opts)
        if DESIGN_MODEL in spec.forwards:
            shown += "; plus the env's design-model options"
        if DESIGN_PRIOR in spec.forwards:
            shown += "; plus <name>_range per range of the env's design prior"
        print(f"  {'':24s} options: {shown}")
    print(f"suites: {', '.join(s.name for s in suites)}")
    print("tasks (`vibrogym bench --task NAME`):")
    for name in available_tasks():
        task = load_task(name)
        print(f"  {task.suite_name:24s} {task.description}")
    print(f"agents: {len(agent_rows())} bundled reference agents (`vibrogym list agents`)")
    return 0
