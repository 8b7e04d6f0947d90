"""``vibrogym evaluate``: score one controller (baseline name or saved agent) on seeded episodes.

``--task NAME`` instead of ``--env`` scores one row of that task's board on its test split
(``--split validation`` for the other) with the board's own numbers
(:mod:`vibrogym.commands._evaluate_task`); ``--format table|json|csv``.

``--scenario`` is a named scenario of the env (``impulse`` ...) or a scenario of a bundled
suite (``unbalance_3000rpm`` of ``standard``; ``SUITE:NAME`` picks one suite's version of a
name several define). A suite scenario brings its suite entry's ``env_kwargs`` and episode
length, so the numbers are those of the suite's leaderboard row. ``--scenario-option
key=value`` adds or overrides scenario options (values read as YAML: numbers, lists ...).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from vibrogym.commands._common import check_env_id, env_scenarios, parse_options, seed
from vibrogym.errors import InputFileError, ParameterError

SHOWN = ("return", "lq_cost", "settling_time_s", "u_peak", "u_saturated_fraction")


def add_parser(sub):
    p = sub.add_parser(
        "evaluate",
        help="score a baseline or saved agent on seeded episodes, or one row of a task's board",
        description="Play a controller through seeded episodes of one env and "
        "scenario and print the benchmark metrics per seed; or, "
        "with --task, play one row on a task's test split and "
        "print the board's numbers for it.",
    )
    p.add_argument("--env", default=None, help="env id, e.g. vibrogym/InvertedL-v1 (or --task)")
    p.add_argument(
        "--task",
        default=None,
        metavar="NAME",
        help="score one row of this task's board (bundled name or YAML path, see "
        "`vibrogym list`): the row beside the open loop and the task's bound, "
        "on its test split; prints the board's columns (score IQM with its "
        "95 %% CI, normalised score, peak command ...) and the score per "
        "scenario with a mean row",
    )
    p.add_argument(
        "--controller",
        default=None,
        help="baseline name (see `vibrogym list`) or a saved agent directory (e.g. "
        "reference_agents/ppo_1e5-inverted_l_impulse-s1, the bundled ones)",
    )
    p.add_argument(
        "--agent",
        default=None,
        metavar="DIR",
        help="with --task: a saved agent directory (as --controller DIR), or a "
        "submission directory runs/NAME of `train --name NAME` (its seeds: "
        "one row)",
    )
    p.add_argument(
        "--split",
        choices=["test", "validation"],
        default="test",
        help="with --task: the split to play (default: test, the board's)",
    )
    p.add_argument(
        "--format",
        choices=["table", "json", "csv"],
        default="table",
        help="with --task: output format (default: table, Markdown)",
    )
    p.add_argument(
        "--store",
        default=None,
        metavar="PATH",
        help="with --task: results store to play into and read from (e.g. "
        "results/tasks.sqlite: runs already there are reused, and its "
        "reference runs give P(improvement)); default: a temporary store, "
        "deleted afterwards",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="with --task: a progress bar on stderr (default off)",
    )
    p.add_argument(
        "--exact-agents",
        action="store_true",
        help="with --task: an agent's network one copy at a time, as per "
        "episode (default: one float32 forward for the batch)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        help="a named scenario of the env, or of a bundled suite's entry for the env "
        "(e.g. unbalance_3000rpm; SUITE:NAME to choose the suite); default: the "
        "env's default scenario",
    )
    p.add_argument(
        "--scenario-option",
        action="append",
        metavar="KEY=VALUE",
        help="scenario option added to / overriding the scenario's, e.g. "
        "--scenario-option speed_rpm=3000 (repeatable; value read as YAML)",
    )
    p.add_argument(
        "--seeds",
        type=seed,
        nargs="+",
        default=None,
        metavar="SEED",
        help="episode seeds (sensor noise, random starts), one row each (default: 0)",
    )
    p.add_argument(
        "--episode-length-s",
        type=float,
        default=None,
        help="episode length in s (default: the suite scenario's, else the env's)",
    )
    p.add_argument(
        "--option",
        action="append",
        metavar="KEY=VALUE",
        help="baseline design option, e.g. --option control_weight_scale=10 (repeatable)",
    )
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first: it registers controllers of your own "
        "(docs/plugins.md; repeatable)",
    )
    p.add_argument(
        "--trust-agent",
        action="store_true",
        help="allow a legacy agent (pickled SB3 model.zip): loading it runs its code",
    )
    return p


def agent_dir(text: str, flag: str) -> Path | None:
    """The agent directory ``text`` names (a path: it holds a ``/`` or exists, relative to
    the working directory or the installed package, :func:`resolve_agent_path`), None
    for a baseline name; an :class:`~vibrogym.errors.InputFileError` naming ``flag`` when
    the path is not a directory. ``--agent`` always names a path."""
    from vibrogym.agents.directory import resolve_agent_path

    if flag != "--agent" and "/" not in text and not Path(text).exists():
        return None
    path = Path(resolve_agent_path(text))
    if not path.exists():
        raise InputFileError(f"{flag} {text!r}: the agent directory does not exist")
    if not path.is_dir():
        from vibrogym.agents.saved_agent import conversion_hint

        raise InputFileError(
            f"{flag} {text!r} is a file, not an agent directory{conversion_hint(path)}"
        )
    return path


def suite_scenarios(env_id: str, name: str) -> list:
    """``(suite name, entry, scenario)`` of every bundled suite whose entry for ``env_id``
    defines scenario ``name`` (``SUITE:NAME`` looks in that suite only)."""
    from vibrogym.evaluation.suites import available_suites, load_suite

    suite_name, _, scen = name.rpartition(":")
    names = [suite_name] if suite_name else available_suites()
    found = []
    for s in names:
        suite = load_suite(s, env_ids=None)
        for entry in suite.entries:
            for sc in entry.scenarios:
                if entry.env_id == env_id and sc.name == scen:
                    found.append((suite.name, entry, sc))
    return found


def resolve_scenario(env_id: str, name: str | None, extra: dict):
    """``(label, options, env_kwargs, episode_length_s)`` of ``--scenario`` (see the module
    docstring); an env's own named scenario wins over a suite's of the same name."""
    from vibrogym.schema import canonical_json

    if name is None:
        return "default", dict(extra), {}, None
    named = env_scenarios(env_id)
    if ":" not in name and name in named:
        return name, {"name": name, **extra}, {}, None
    found = suite_scenarios(env_id, name)
    if not found:
        raise ParameterError(
            f"--scenario {name!r} is not one of the env's {named} or a "
            f"bundled suite's scenarios for {env_id} (see `vibrogym list`)"
        )
    configs = {
        canonical_json([e.env_kwargs, sc.options, sc.episode_length_s or e.episode_length_s])
        for _, e, sc in found
    }
    if len(configs) > 1:
        choices = ", ".join(f"{s}:{sc.name}" for s, _, sc in found)
        raise ParameterError(f"--scenario {name!r} differs between suites; choose one of {choices}")
    suite, entry, sc = found[0]
    return (
        f"{suite}:{sc.name}",
        {**sc.options, **extra},
        dict(entry.env_kwargs),
        sc.episode_length_s or entry.episode_length_s,
    )


def _controller_spec(args, options):
    from vibrogym.evaluation.suites import ControllerSpec

    path = agent_dir(args.controller, "--controller")
    if path is not None:
        if options:
            raise ParameterError(
                f"--option {sorted(options)} applies to baselines; a saved "
                f"agent takes no design options"
            )
        return ControllerSpec(label=path.name, agent=str(path.resolve()))
    return ControllerSpec(label=args.controller, baseline=args.controller, options=options)


def _row(seed_: int, metrics: dict) -> str:
    cells = []
    for k in SHOWN:
        v = metrics.get(k, math.nan)
        cells.append(
            f"{'did not settle':>20s}" if k == "settling_time_s" and math.isinf(v) else f"{v:20.4g}"
        )
    att = {
        k.replace("_attenuation_db_", "/"): round(v, 1)
        for k, v in metrics.items()
        if "_attenuation_db_" in k
    }
    return f"{seed_:<4d}  " + "  ".join(cells) + f"  {att}"


def observed(job) -> dict:
    """The :data:`~vibrogym.evaluation.runner.OBSERVATION_KWARGS` a saved agent's job is
    played with (its own, from ``agent.json``; :func:`vibrogym.evaluation.runner.make_env`)."""
    from vibrogym.evaluation.runner import OBSERVATION_KWARGS, make_env

    env = make_env(job)
    try:
        config = env.unwrapped.config  # obs_window; obs_actions / obs_speed if the env has one
        played = {
            **{k: getattr(config, k) for k in OBSERVATION_KWARGS if hasattr(config, k)},
            "observation": env.unwrapped.observation_mode,
        }
    finally:
        env.close()
    return {k: played[k] for k in OBSERVATION_KWARGS if k in played}


def run(args) -> int:
    from vibrogym.baselines import load_plugin
    from vibrogym.evaluation.preflight import check_jobs
    from vibrogym.evaluation.batched import run_batch
    from vibrogym.evaluation.suites import Job

    for module in args.plugin:
        load_plugin(module)
    options = parse_options(args.option)
    if args.task is not None:
        from vibrogym.commands._evaluate_task import evaluate_task

        return evaluate_task(args, options)
    for flag in ("agent", "store"):
        if getattr(args, flag) is not None:
            raise ParameterError(f"--{flag}: only with --task (without it: --controller DIR)")
    if args.format != "table" or args.split != "test":
        raise ParameterError("--format and --split: only with --task NAME")
    if args.env is None or args.controller is None:
        raise ParameterError("give --env ID and --controller NAME|DIR, or --task NAME")
    env_id = check_env_id(args.env)
    args.seeds = args.seeds or [0]
    extra = parse_options(args.scenario_option, flag="--scenario-option")
    label, scenario_options, env_kwargs, length = resolve_scenario(env_id, args.scenario, extra)
    spec = _controller_spec(args, options)
    jobs = [
        Job(
            suite="evaluate",
            env_id=env_id,
            scenario=label,
            controller=spec.label,
            seed=s,
            scenario_options=scenario_options,
            controller_spec=spec,
            episode_length_s=length if args.episode_length_s is None else args.episode_length_s,
            env_kwargs=env_kwargs,
        )
        for s in args.seeds
    ]
    # nothing is printed before a bad name, option or (untrusted) agent is reported
    check_jobs(jobs, args.trust_agent)
    # the seeds play as one vector env (rows equal to the per-episode ones to rounding)
    results = run_batch(jobs, trust_agents=args.trust_agent)
    for i, (job, (metrics, _, _)) in enumerate(zip(jobs, results)):
        if i == 0:  # after the design too: a failing design prints no table
            print(f"{env_id} / {label} / {spec.label}")
            if env_kwargs or extra or job.episode_length_s:
                print(
                    f"  env_kwargs {env_kwargs}, scenario options {scenario_options}, "
                    f"episode length {job.episode_length_s or 'default'} s"
                )
            if spec.agent is not None:
                print(f"  the agent's observation settings (as trained): {observed(job)}")
            print(
                "seed  " + "  ".join(f"{k:>20s}" for k in SHOWN) + "  attenuation (dB, mode/sensor)"
            )
        print(_row(job.seed, metrics))
    return 0
