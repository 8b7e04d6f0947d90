"""``vibrogym convert``: write agents from elsewhere in the safe format (no pickles after it).

Three sources, each needing ``--trust-agent`` because it reads pickles (unpickling runs any
code its author put in the file):

* ``vibrogym convert DIR [DIR ...]``: legacy vibrogym agent directories (format 1, a pickled
  ``model.zip``), converted in place (:func:`vibrogym.agents.saved_agent.convert_agent`);
* ``vibrogym convert --from-zoo RUN_DIR --output DIR``: an rl-baselines3-zoo run directory
  (``logs/ppo/vibrogym-InvertedL-v1_1``): its algorithm, env id, env keyword arguments,
  normalisation, seed and hyper-parameters are read from the run
  (:func:`vibrogym.agents.zoo.import_zoo_run`);
* ``vibrogym convert --from-sb3 MODEL.zip --algo ALGO --env ID --output DIR``: any SB3
  ``model.save`` archive (with ``--vecnormalize PKL`` and ``--env-kwargs`` when it trained
  with them; :func:`vibrogym.agents.zoo.import_sb3`).

The observation scaling is set from the env id (every vibrogym ``-v1`` id observes scaled
signals), so the written agent plays as it trained; then ``vibrogym evaluate --agent DIR``
(or ``--controller DIR``) scores it without ``--trust-agent``.
"""

from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser(
        "convert",
        help="write a legacy agent, an rl-zoo3 run or an SB3 model.zip in the safe agent format",
        description="Convert agents whose files are pickles (legacy vibrogym "
        "agents, rl-baselines3-zoo runs, SB3 model.zip) to the "
        "safe format (weights as safetensors, plain-data "
        "normalisation), which loads without unpickling. Reading "
        "the pickles runs their code: --trust-agent is required.",
    )
    p.add_argument(
        "dirs",
        nargs="*",
        metavar="DIR",
        help="legacy vibrogym agent directories (model.zip), converted in place",
    )
    p.add_argument(
        "--from-zoo",
        metavar="RUN_DIR",
        type=Path,
        default=None,
        help="an rl-zoo3 run directory (<log folder>/<algo>/<env name>_<id>, or "
        "its <env name>/ folder): algorithm, env, env kwargs, normalisation "
        "and seed come from its args.yml, config.yml and vecnormalize.pkl",
    )
    p.add_argument(
        "--zoo-model",
        choices=["final", "best"],
        default="final",
        help="with --from-zoo: the final model (<env name>.zip, default) or the "
        "best evaluation's (best_model.zip)",
    )
    p.add_argument(
        "--from-sb3",
        metavar="MODEL_ZIP",
        type=Path,
        default=None,
        help="an SB3 model archive (model.save); needs --algo and --env",
    )
    p.add_argument("--algo", default=None, help="with --from-sb3: ppo, sac, td3 or recurrent_ppo")
    p.add_argument(
        "--env",
        metavar="ID",
        default=None,
        help="with --from-sb3: the vibrogym env id it trained on",
    )
    p.add_argument(
        "--env-kwargs",
        metavar="YAML",
        default=None,
        help="with --from-sb3: the env keyword arguments it trained with, as a "
        "YAML mapping, e.g. '{scenario: impulse}' (default: none)",
    )
    p.add_argument(
        "--vecnormalize",
        metavar="PKL",
        type=Path,
        default=None,
        help="with --from-sb3: the VecNormalize.save pickle it trained with",
    )
    p.add_argument(
        "--output",
        metavar="DIR",
        type=Path,
        default=None,
        help="with --from-zoo / --from-sb3: the agent directory to write (new or empty)",
    )
    p.add_argument(
        "--name",
        default=None,
        help="with --from-zoo / --from-sb3: the submission name, the agent's "
        "board row (default: <algo>-<env>-<steps>, as train names a run; "
        "never a bundled agent family's, e.g. ppo)",
    )
    p.add_argument(
        "--trust-agent",
        action="store_true",
        help="required: the files are pickles, and reading them runs their code",
    )
    p.add_argument(
        "--keep-legacy",
        action="store_true",
        help="with DIR: keep model.zip beside the converted weights",
    )
    return p


def _env_kwargs(text: str | None) -> dict:
    from vibrogym.errors import ParameterError
    from vibrogym.safe_yaml import YAMLInputError, load_yaml

    if text is None:
        return {}
    try:
        value = load_yaml(text)
    except YAMLInputError as exc:
        raise ParameterError(f"--env-kwargs: {exc}") from None
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ParameterError(f"--env-kwargs {text!r} is not a YAML mapping of names")
    return value


def run(args) -> int:
    from vibrogym.errors import ParameterError

    sources = [
        f
        for f, given in (
            ("DIR", bool(args.dirs)),
            ("--from-zoo", args.from_zoo),
            ("--from-sb3", args.from_sb3),
        )
        if given
    ]
    if len(sources) != 1:
        raise ParameterError(
            f"give exactly one of DIR ..., --from-zoo RUN_DIR or --from-sb3 "
            f"MODEL_ZIP (got {', '.join(sources) or 'none'})"
        )
    if args.dirs:
        for flag in ("output", "name", "algo", "env", "env_kwargs", "vecnormalize"):
            if getattr(args, flag) is not None:
                raise ParameterError(
                    f"--{flag.replace('_', '-')} goes with --from-zoo or "
                    f"--from-sb3, not with legacy agent directories"
                )
        from vibrogym.agents.saved_agent import convert_agent

        for d in args.dirs:
            agent = convert_agent(d, trust=args.trust_agent, keep_legacy=args.keep_legacy)
            print(f"{d}: safe format (format_version {agent.metadata['format_version']})")
        return 0
    if args.output is None:
        raise ParameterError(f"{sources[0]} needs --output DIR (the agent directory to write)")
    from vibrogym.agents import zoo

    name = None
    if args.name is not None:
        from vibrogym.agents.submission import check_name

        name = check_name(args.name)
    if args.from_zoo is not None:
        for flag in ("algo", "env", "env_kwargs", "vecnormalize"):
            if getattr(args, flag) is not None:
                raise ParameterError(
                    f"--{flag.replace('_', '-')} goes with --from-sb3; an "
                    f"rl-zoo3 run says it itself"
                )
        agent = zoo.import_zoo_run(
            args.from_zoo, args.output, trust=args.trust_agent, model=args.zoo_model, name=name
        )
    else:
        missing = [f"--{f}" for f in ("algo", "env") if getattr(args, f) is None]
        if missing:
            raise ParameterError(
                f"--from-sb3 needs {' and '.join(missing)} (a model.zip does not record its env id)"
            )
        agent = zoo.import_sb3(
            args.from_sb3,
            args.output,
            algo=args.algo,
            env_id=args.env,
            env_kwargs=_env_kwargs(args.env_kwargs),
            vecnormalize=args.vecnormalize,
            trust=args.trust_agent,
            name=name,
        )
    norm = "normalised observations" if agent.metadata["normalize"] else "no normalisation"
    print(
        f"{agent.path}: {agent.algo} agent {agent.name!r} on {agent.env_id} "
        f"(env_kwargs {agent.env_kwargs}, {norm}, {agent.num_timesteps} steps, "
        f"seed {agent.seed}); play it with: vibrogym evaluate --env {agent.env_id} "
        f"--controller {agent.path}"
    )
    return 0
