"""``vibrogym train``: train a stable-baselines3 / sb3-contrib or an APG agent on a vibrogym env.

Example::

    vibrogym train --algo ppo --env vibrogym/InvertedL-v1 --total-steps 200000 --seed 1 \\
        --output agents/ppo-InvertedL-v1

or on a benchmark task's training distribution (env id and kwargs from the task; each env copy
draws every episode's scenario with its own generator; evaluation on the task's first
validation scenario unless ``--eval-scenario``)::

    vibrogym train --algo ppo --task inverted_l_payload --total-steps 200000 --seed 1

Hyper-parameters come from ``vibrogym/configs/agents/<algo>.yml`` (or ``--config``); the flags
override ``n_timesteps`` and ``n_envs``. The seed (drawn from the OS when not given) is
printed and saved in the agent's ``agent.json``. Needs the ``rl`` extra (torch, SB3).

``--algo apg`` (:mod:`vibrogym.agents.apg`: analytic policy gradient, back-propagation
through the differentiable torch backend) needs ``--task``; it takes ``--policy
linear|mlp`` and ``--horizon H`` and selects its checkpoint on the task's validation split::

    vibrogym train --algo apg --task inverted_l_payload --seed 1 --output agents/apg-s1

``--sweep PLAN`` runs a declared sweep instead (:mod:`vibrogym.tasks.sweep`): per (task,
family) of the plan an Optuna search on the validation split, then every seed at the full
budget with the best values, as Ray tasks (``--backend ray``, local with ``--workers`` CPUs
or a cluster with ``--address``) or in this process (``--backend serial``); resumable::

    vibrogym train --sweep reference --dry-run
    vibrogym train --sweep reference --backend ray --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import re
from typing import cast
from pathlib import Path

from vibrogym.agents.hyperparams import ALL_ALGOS, POLICIES, check_env_id, load_config, parse_number
from vibrogym.commands._common import seed as seed_type
from vibrogym.errors import ParameterError

#: ``--backend`` of ``--sweep`` (:data:`vibrogym.tasks.sweep.BACKENDS`).
BACKENDS = ("ray", "serial")
#: Flags of a single training run, refused with ``--sweep`` (the plan declares them).
_SINGLE_RUN = (
    "algo",
    "env",
    "task",
    "config",
    "total_steps",
    "seed",
    "n_envs",
    "resume",
    "name",
    "trust_agent",
    "checkpoint_freq",
    "eval_freq",
    "eval_scenario",
    "policy",
    "horizon",
)
#: Flags that only mean something with ``--sweep``.
_SWEEP_ONLY = ("backend", "address", "workers", "only")


def _positive_int(name, low=1):
    def parse(text: str) -> int:
        try:
            return parse_number(name, text, integer=True, low=low)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def default_output(algo: str, task, env_id: str, seed: int) -> Path:
    """The agent directory of a run without ``--output``, the same layout for every family:
    ``runs/<algo>-<task name>-s<seed>`` on a task (as the bundled
    ``reference_agents/<family>-<task>-s<seed>``), else ``runs/<algo>-<env name>-s<seed>``
    (``InvertedL-v1`` for ``vibrogym/InvertedL-v1``)."""
    where = task.name if task is not None else env_id.split("/")[-1]
    return Path("runs") / f"{algo}-{re.sub(r'[^A-Za-z0-9._-]+', '-', where)}-s{seed}"


def _name(text: str) -> str:
    """``--name``: a submission name (:func:`vibrogym.agents.submission.check_name`)."""
    from vibrogym.agents.submission import SubmissionError, check_name

    try:
        return check_name(text)
    except SubmissionError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--name ")) from None


def submission_name(args, task, budget: int) -> str:
    """The run's submission name: ``--name``, else the name of the agent directory it
    resumes (``--resume DIR``: the run continues that submission; a bundled agent's name
    is never inherited), else
    :func:`~vibrogym.agents.submission.default_name` of the algorithm, the task (or env)
    and the requested budget."""
    from vibrogym.agents.submission import default_name, is_bundled, submission

    if args.name is not None:
        return args.name
    resume = getattr(args, "resume", None)
    if resume is not None and Path(resume, "agent.json").is_file() and not is_bundled(resume):
        return submission(resume).name
    where = task.name if task is not None else args.env.split("/")[-1]
    return default_name(args.algo, where, budget)


def output_dir(args, task, env_id: str, seed: int) -> Path:
    """``--output``, else ``runs/<name>/s<seed>`` with ``--name`` (a submission directory:
    ``--agent runs/<name>`` then takes every seed as one row), else
    :func:`default_output`."""
    if args.output is not None:
        return args.output
    if args.name is not None:
        return Path("runs") / args.name / f"s{seed}"
    return default_output(args.algo, task, env_id, seed)


def summary(result, task) -> dict:
    """The end-of-training summary of every family: where the agent went, its submission
    name and board row (``<name>+<recipe>``, :mod:`vibrogym.agents.submission`), its seed, env
    steps, wall time (s), and on a task the checkpoint selected on the validation split
    (``selected_step``) with its score ``validation_<score>_mean`` (the mean of the
    task's primary score over the validation runs, :data:`vibrogym.agents.validation.SELECTION_RULE`);
    non-finite values become None (strict JSON)."""
    meta = result.agent.metadata
    selection = meta.get("selection") or {}
    m = result.metrics
    from vibrogym.agents.submission import submission

    out = {
        "agent": str(result.agent.path),
        "name": meta.get("name"),
        "board_row": submission(result.agent.path, meta).family,
        "seed": result.seed,
        "num_timesteps": result.num_timesteps,
        "wall_time_s": round(result.wall_time_s, 1),
    }
    if task is not None:
        out["selected_step"] = selection.get("step", m.get("selected_step"))
        out[f"validation_{task.primary_score}_mean"] = selection.get(
            "score", m.get("validation_score")
        )
    out.update({f"eval_{k}": m.get(k) for k in ("return", "lq_cost", "settling_time_s") if k in m})
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in out.items()}


def print_summary(result, task) -> None:
    """:func:`summary` as a sentence, then as one JSON line (the last line: scripts read it)."""
    s = summary(result, task)
    chosen = ""
    if task is not None:
        score = s[f"validation_{task.primary_score}_mean"]
        chosen = (
            f"; selected on validation: step {s['selected_step']}, mean "
            f"{task.primary_score} {'-' if score is None else format(score, '.4g')}"
        )
    print(
        f"vibrogym train: done: {s['num_timesteps']} env steps in {s['wall_time_s']} s"
        f"{chosen}; agent in {s['agent']} (board row {s['board_row']})",
        flush=True,
    )
    print(json.dumps(s, allow_nan=False))


def _os_seed() -> int:
    """A seed drawn from the OS (printed and saved with the agent)."""
    import numpy as np

    # a fresh SeedSequence's entropy is an int drawn from the OS
    return int(cast(int, np.random.SeedSequence().entropy) % (2**31 - 1))


def add_parser(sub):
    p = sub.add_parser(
        "train",
        help="train an RL agent (stable-baselines3) on an env",
        description="Train a stable-baselines3 / sb3-contrib agent on a vibrogym env and save "
        "it as an agent directory (model, normalisation, config, metrics).",
    )
    p.add_argument(
        "--algo",
        choices=ALL_ALGOS,
        default=None,
        help="the algorithm (apg: analytic policy gradient through the "
        "differentiable torch backend, with --task); required unless --sweep",
    )
    p.add_argument(
        "--env",
        metavar="ID",
        default=None,
        help="env id, e.g. vibrogym/InvertedL-v1 (default: the --task's env)",
    )
    p.add_argument(
        "--task",
        metavar="NAME",
        default=None,
        help="train on this benchmark task's training distribution (bundled name "
        "or .yaml path, see 'vibrogym list'): its env and kwargs, a fresh "
        "scenario per episode and copy",
    )
    p.add_argument(
        "--config",
        metavar="PATH",
        type=Path,
        default=None,
        help="hyper-parameter YAML (default vibrogym/configs/agents/<algo>.yml)",
    )
    p.add_argument(
        "--total-steps",
        metavar="N",
        type=_positive_int("--total-steps"),
        default=None,
        help="training budget in env steps (default: the config's n_timesteps; "
        "with --resume: the total including the checkpoint's steps); PPO "
        "rounds it up to whole rollouts and refuses less than one",
    )
    p.add_argument(
        "--seed",
        metavar="S",
        type=seed_type,
        default=None,
        help="random seed (default: drawn from the OS, printed and saved)",
    )
    p.add_argument(
        "--n-envs",
        metavar="K",
        type=_positive_int("--n-envs"),
        default=None,
        help="parallel env copies (default: the config's n_envs)",
    )
    p.add_argument(
        "--name",
        metavar="NAME",
        type=_name,
        default=None,
        help="submission name, written to agent.json: board rows group the seeds "
        "of one name and recipe (default <algo>-<task or env>-<budget>, "
        "e.g. ppo-inverted_l_payload-2e5; a bundled agent family's name is "
        "refused)",
    )
    p.add_argument(
        "--output",
        metavar="DIR",
        type=Path,
        default=None,
        help="agent directory to write (default runs/<name>/s<seed> with --name, "
        "else runs/<algo>-<task>-s<seed> with --task, else "
        "runs/<algo>-<env>-s<seed>; every algorithm alike)",
    )
    p.add_argument(
        "--resume",
        metavar="CHECKPOINT",
        type=Path,
        default=None,
        help="continue from a safe-format agent directory, or (with --trust-agent) "
        "a pickled checkpoint .zip (DIR/logs/checkpoints) or legacy agent",
    )
    p.add_argument(
        "--trust-agent",
        action="store_true",
        default=None,
        help="with --resume: allow a pickled checkpoint or legacy agent, whose "
        "loading runs any code its author put in it",
    )
    p.add_argument(
        "--checkpoint-freq",
        metavar="N",
        type=_positive_int("--checkpoint-freq", low=0),
        default=None,
        help="env steps between checkpoints (default total/5, at least one rollout "
        "of n_steps x n_envs; 0 disables)",
    )
    p.add_argument(
        "--eval-freq",
        metavar="N",
        type=_positive_int("--eval-freq", low=0),
        default=None,
        help="env steps between evaluations on the fixed scenario (default total/5, at "
        "least one rollout; 0: only at the end)",
    )
    p.add_argument(
        "--eval-scenario",
        metavar="NAME",
        default=None,
        help="named scenario of the evaluation episode (default: the env's default)",
    )
    p.add_argument(
        "--eval-seed",
        metavar="S",
        type=seed_type,
        default=0,
        help="seed of the evaluation episode (default 0)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="show a progress bar (default on; apg prints a line per validation)",
    )
    p.add_argument(
        "--policy",
        choices=POLICIES["apg"],
        default=None,
        help="apg only: the policy (default: the config's; linear = ARX output "
        "feedback on the history, mlp = a small network on it)",
    )
    p.add_argument(
        "--horizon",
        metavar="H",
        type=_positive_int("--horizon"),
        default=None,
        help="apg only: env steps per truncated back-propagation window (default: the config's)",
    )
    g = p.add_argument_group("sweeps (docs/agents.md, 'Sweeps')")
    g.add_argument(
        "--sweep",
        metavar="PLAN",
        default=None,
        help="run a sweep plan (bundled name, e.g. 'reference', or .yaml path): "
        "Optuna searches on validation, then the final runs; resumable. "
        "--output names its output folder (default: the plan's)",
    )
    g.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="with --sweep: ray (Ray tasks, default) or serial (this process, "
        "one run after another)",
    )
    g.add_argument(
        "--address",
        metavar="ADDR",
        default=None,
        help="with --sweep --backend ray: a Ray cluster's address (e.g. auto, "
        "ray://HEAD:10001; default: a local Ray instance)",
    )
    g.add_argument(
        "--workers",
        metavar="N",
        type=_positive_int("--workers"),
        default=None,
        help="with --sweep: CPUs of the local Ray instance, one run each (default: the CPU count)",
    )
    g.add_argument(
        "--only",
        metavar="NAME",
        nargs="+",
        default=None,
        help="with --sweep: only the entries of these tasks, families or task/family pairs",
    )
    g.add_argument(
        "--dry-run",
        action="store_true",
        help="with --sweep: list the runs it would do and which are finished, train nothing",
    )
    return p


#: Flags of the SB3 trainers that apg does not take.
_NOT_APG = ("resume", "trust_agent", "checkpoint_freq", "eval_scenario")


def _run_apg(args, task, config) -> int:
    """``vibrogym train --algo apg``: :func:`vibrogym.agents.apg.train` on ``task``."""
    from vibrogym.agents.hyperparams import from_dict
    from vibrogym.errors import MissingDependencyError

    if task is None:
        raise ParameterError(
            "--algo apg trains on a task's training distribution and selects "
            "on its validation split: give --task NAME (see 'vibrogym list')"
        )
    given = [f"--{k.replace('_', '-')}" for k in _NOT_APG if getattr(args, k) is not None]
    if given:
        raise ParameterError(
            f"{', '.join(given)}: not available with --algo apg (it selects "
            f"the checkpoint on the task's validation split itself)"
        )
    changes = {
        k: v for k, v in (("policy", args.policy), ("horizon", args.horizon)) if v is not None
    }
    if changes:
        config = from_dict("apg", config.env_id, {**config.to_dict(), **changes}, config.source)
    try:
        from vibrogym.agents import apg
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            f"train --algo apg needs {exc.name} (pip install 'vibrogym[rl]')", name=exc.name
        ) from exc
    seed = args.seed if args.seed is not None else _os_seed()
    output = output_dir(args, task, config.env_id, seed)
    name = submission_name(args, task, config.n_timesteps)
    print(
        f"vibrogym train: {name}: algo apg ({config.policy} policy), task "
        f"{task.suite_name} (training distribution), seed {seed}, {config.n_timesteps} "
        f"steps on {config.n_envs} copies, config {config.source}, output {output}",
        flush=True,
    )
    result = apg.train(
        config,
        output,
        task=task,
        seed=seed,
        eval_freq=args.eval_freq,
        verbose=args.progress,
        name=name,
    )
    print_summary(result, task)
    return 0


def _run_sweep(args) -> int:
    """``vibrogym train --sweep PLAN``: :func:`vibrogym.tasks.sweep.run_sweep`."""
    from vibrogym.tasks.sweep import run_sweep
    from vibrogym.tasks.sweep_plan import load_plan

    given = [f"--{k.replace('_', '-')}" for k in _SINGLE_RUN if getattr(args, k) is not None]
    if given:
        raise ParameterError(
            f"{', '.join(given)}: not with --sweep (the plan declares each "
            f"run's task, algorithm, config, budget and seeds)"
        )
    backend = args.backend or "ray"
    if args.address is not None and backend != "ray":
        raise ParameterError("--address: only with --backend ray")
    plan = load_plan(args.sweep).select(args.only)
    counts = run_sweep(
        plan,
        backend=backend,
        workers=args.workers,
        address=args.address,
        output=args.output,
        dry_run=args.dry_run,
        echo=lambda line: print(line, flush=True),
    )
    print(json.dumps({"sweep": plan.name, **counts}))
    return 1 if counts.get("failed") else 0


def run(args) -> int:
    if getattr(args, "sweep", None) is not None:
        return _run_sweep(args)
    sweep_flags = [
        f"--{k.replace('_', '-')}" for k in _SWEEP_ONLY if getattr(args, k, None) is not None
    ]
    sweep_flags += ["--dry-run"] if getattr(args, "dry_run", False) else []
    if sweep_flags:
        raise ParameterError(f"{', '.join(sweep_flags)}: only with --sweep PLAN")
    if args.algo is None:
        raise ParameterError(
            "give --algo ALGO (one of " + ", ".join(ALL_ALGOS) + ") or --sweep PLAN"
        )
    task = None
    if args.task is not None:
        from vibrogym.tasks import load_task

        task = load_task(args.task)
        if args.env is not None and args.env != task.env_id:
            raise ParameterError(
                f"--env {args.env!r} differs from --task {task.name!r}'s env "
                f"{task.env_id!r}; leave --env out"
            )
        args.env = task.env_id
    elif args.env is None:
        raise ParameterError("give --env ID or --task NAME")
    check_env_id(args.env)
    config = load_config(args.algo, args.env, args.config)
    apg_only = [
        f for f, v in (("--policy", args.policy), ("--horizon", args.horizon)) if v is not None
    ]
    if apg_only and args.algo != "apg":
        raise ParameterError(f"{', '.join(apg_only)}: only with --algo apg")
    if args.trust_agent and args.resume is None:
        raise ParameterError("--trust-agent: only with --resume (the checkpoint it trusts)")
    changes = {}
    if args.n_envs is not None:
        changes["n_envs"] = args.n_envs
    if args.total_steps is not None:
        changes["n_timesteps"] = args.total_steps
    if changes:
        config = config.replace(**changes)
    if args.algo == "apg":
        return _run_apg(args, task, config)

    import gymnasium as gym

    from vibrogym.errors import MissingDependencyError

    try:
        from vibrogym.agents.train import EvalSettings, check_budget, train
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            f"train needs {exc.name} (pip install 'vibrogym[rl]')", name=exc.name
        ) from exc
    total = config.n_timesteps
    steps = check_budget(config, total) if args.resume is None else total
    rounded = f" ({args.algo} runs {steps}: whole rollouts)" if steps != total else ""
    scenario = None if args.eval_scenario is None else {"name": args.eval_scenario}
    probe_kwargs = dict(config.env_kwargs)
    if task is not None:  # a config that contradicts the task's declared observation fails now
        probe_kwargs = task.learner_env_kwargs(probe_kwargs)
        if scenario is None:  # checkpoint selection looks at validation, never at test
            scenario = dict(task.validation.scenarios[0].options)
    with gym.make(args.env, **probe_kwargs) as probe:  # a bad scenario fails now
        probe.reset(seed=args.eval_seed, options=scenario)
    seed = args.seed if args.seed is not None else _os_seed()
    output = output_dir(args, task, args.env, seed)
    name = submission_name(args, task, total)
    on_task = "" if task is None else f", task {task.suite_name} (training distribution)"
    print(
        f"vibrogym train: {name}: algo {args.algo}, env {args.env}{on_task}, seed {seed}, "
        f"{total} steps on {config.n_envs} copies{rounded}, config {config.source}, "
        f"output {output}",
        flush=True,
    )
    freq = total // 5 if args.eval_freq is None else args.eval_freq
    settings = EvalSettings(scenario=scenario, seed=args.eval_seed, freq=freq)
    result = train(
        config,
        output,
        seed=seed,
        resume=args.resume,
        progress=args.progress,
        checkpoint_freq=args.checkpoint_freq,
        eval_settings=settings,
        task=task,
        trust_resume=bool(args.trust_agent),
        name=name,
    )
    print_summary(result, task)
    return 0
