"""The jobs of a task's test split: every applicable baseline plus saved agents.

Agents are labelled by their submission identity (:mod:`vibrogym.agents.submission`):
``<family>.s<training seed>`` (:func:`~vibrogym.agents.submission.agent_label`), the family
a bundled reference agent's ``name`` (``ppo``, ``ppo_1e5``: the labels, hence the job keys,
of the committed results), any other agent's ``<name>+<recipe digest>``, so the task
leaderboard (:mod:`vibrogym.evaluation.task_board`) aggregates the training seeds of one
submission into one row (:func:`~vibrogym.agents.submission.split_label` reads the label
back) and a user's agent never joins a bundled row. An agent trained on another task than
the board's gets a note (:meth:`vibrogym.tasks.Task.training_note`).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

from vibrogym.agents.submission import REFERENCE_AGENTS, split_label
from vibrogym.evaluation.suites import ALL_BASELINES, ControllerSpec, Job, expand
from vibrogym.tasks.spec import Task, TaskError

__all__ = ["agent_jobs", "bundled_agents", "row_jobs", "task_jobs"]


def bundled_agents(env_id: str, task: str | tuple[str, ...] | None = None) -> list[Path]:
    """The committed reference agents (``vibrogym/reference_agents/*``) trained on ``env_id``.

    With ``task`` (a suite name ``<name>-v<version>``, or several: a task's
    :attr:`~vibrogym.tasks.Task.training_suite_names`, the versions that share its training
    distribution): those trained on one of them (``agent.json["evaluation"]["task"]``)
    where there are any, else those trained on no task (an agent of another task never
    appears on this one's board).
    """
    from vibrogym.agents.directory import load_agent
    from vibrogym.agents.saved_agent import is_agent_dir

    if not REFERENCE_AGENTS.is_dir():
        return []
    found = {}
    for d in sorted(REFERENCE_AGENTS.iterdir()):
        if is_agent_dir(d):
            agent = load_agent(d)
            if agent.env_id == env_id:
                found[d] = (agent.metadata.get("evaluation") or {}).get("task")
    if task is None:
        return list(found)
    names = (task,) if isinstance(task, str) else tuple(task)
    mine = [d for d, t in found.items() if t in names]
    return mine or [d for d, t in found.items() if t is None]


def _declared(task: Task, available) -> list[ControllerSpec]:
    """The task's controller specs with ``"*"`` expanded (every applicable baseline, sorted)
    and ``open_loop`` added if missing; options as the task declares them."""
    explicit = {c.label for c in task.controllers if c.label != ALL_BASELINES}
    out = []
    for c in task.controllers:
        if c.label != ALL_BASELINES:
            out.append(c)
            continue
        out += [
            ControllerSpec(label=n, baseline=n)
            for n in sorted(available(task.env_id))
            if n not in explicit
        ]
    if not any(c.label == "open_loop" for c in out):
        out.insert(0, ControllerSpec(label="open_loop", baseline="open_loop"))
    return out


def _prior(task: Task, c: ControllerSpec) -> dict:
    """``{"prior": ...}`` for an equal-prior baseline without options of its own, else {}."""
    return (
        {"prior": task.prior.as_dict()}
        if c.baseline in task.equal_prior_baselines and not c.options
        else {}
    )


def _published(task: Task, c: ControllerSpec) -> ControllerSpec:
    """``c`` as the board plays it without a validation selection: its declared options
    plus the prior (:func:`_prior`), labelled :func:`~vibrogym.tasks.tuning.published_label`
    (``lqg.published``) when the task tunes it."""
    from vibrogym.tasks.tuning import published_label

    prior = _prior(task, c)
    if c.baseline in task.tuning and c.label == c.baseline:
        return ControllerSpec(
            label=published_label(c.label), baseline=c.baseline, options={**c.options, **prior}
        )
    return dataclasses.replace(c, options={**c.options, **prior}) if prior else c


def _baselines(task: Task, available, selections) -> list[ControllerSpec]:
    """The task's controller specs (:func:`_declared`), the equal-prior baselines given the
    declared prior (``options={"prior": task.prior.as_dict()}``) unless the task sets their
    options, and each tuned baseline twice: with its selected options under its own name
    and with its defaults as :func:`~vibrogym.tasks.tuning.published_label`
    (``lqg.published``, :func:`_published`)."""
    out = _declared(task, available)
    tuned = [c.label for c in out if c.baseline in task.tuning and c.label == c.baseline]
    missing = [b for b in tuned if b not in (selections or {})]
    if missing:
        raise TaskError(
            f"task {task.name!r} tunes {missing} on its validation split: pass "
            f"their selections (vibrogym.tasks.tuning.select after the "
            f"validation_jobs ran; bench --task does both)"
        )
    specs = []
    for c in out:
        if c.label in tuned:
            specs.append(
                ControllerSpec(
                    label=c.label,
                    baseline=c.baseline,
                    options={**selections[c.label].options, **_prior(task, c)},
                )
            )
        specs.append(_published(task, c))
    return specs


def row_jobs(
    task: Task,
    *,
    agent=None,
    baseline: str | None = None,
    options=None,
    split: str = "test",
    available=None,
) -> tuple[str, list[Job]]:
    """The jobs that score one row of ``task``'s board on ``split`` (``vibrogym evaluate
    --task``): the row's own, plus the open loop (the score's denominator) and the task's
    ``normalise_by`` bound (the normalised score's 1), so the board's own aggregation
    (:func:`vibrogym.evaluation.task_board.build_board`) gives the row its numbers.

    Parameters
    ----------
    task : Task
    agent : str or Path, optional
        A saved agent directory, or a submission directory of several training seeds
        (:func:`~vibrogym.agents.submission.agent_dirs`), labelled as on the board.
    baseline : str, optional
        A baseline name (exactly one of ``agent`` and ``baseline``). A baseline the task
        tunes plays as its as-published row (``lqg.published``, the board's spec: the
        selection needs the whole validation grid, ``bench --task``); with ``options`` it
        plays those options, labelled :func:`~vibrogym.tasks.tuning.grid_label`.
    options : dict, optional
        Design options of ``baseline``.
    split : {"test", "validation"}
    available : callable, optional
        ``available(env_id) -> baseline names`` (default: the baseline registry).

    Returns
    -------
    (label, jobs)
        The row's name on the board (an agent's family, ``<name>+<recipe>``; a baseline's
        label) and the jobs (suite ``task.suite(split).name``).
    """
    from vibrogym import baselines
    from vibrogym.tasks.tuning import grid_label

    if (agent is None) == (baseline is None):
        raise TaskError("row_jobs: give exactly one of agent and baseline")
    available = baselines.available if available is None else available
    declared = {c.label: c for c in _declared(task, available)}
    context = ["open_loop"] + ([task.normalise_by] if task.normalise_by else [])
    specs = [
        _published(task, declared.get(n) or ControllerSpec(label=n, baseline=n)) for n in context
    ]
    if agent is not None:  # one agent directory or a submission's (its seeds: one row)
        found = _agent_specs(task, [agent], False, {s.label for s in specs})
        if not found:  # stable-baselines3 missing (_agent_specs printed a note)
            from vibrogym.errors import MissingDependencyError

            raise MissingDependencyError(
                "playing a saved agent needs stable-baselines3 and "
                "torch: pip install 'vibrogym[rl]'",
                name="stable_baselines3",
            )
        families = sorted({split_label(s.label)[0] for s in found})
        if len(families) > 1:
            raise TaskError(
                f"agent {str(agent)!r} holds {len(families)} submissions "
                f"{families} (different names or recipes): name one of its "
                f"agent directories"
            )
        label = families[0]
        return label, expand(task.suite(split, controllers=specs + found), available=available)
    if baseline is None:  # (neither: refused above; this tells the checker)
        raise TaskError("row_jobs: give exactly one of agent and baseline")
    if options:
        own = ControllerSpec(
            label=grid_label(baseline, options),
            baseline=baseline,
            options={**options, **_prior(task, ControllerSpec(label=baseline, baseline=baseline))},
        )
    else:
        own = _published(
            task, declared.get(baseline) or ControllerSpec(label=baseline, baseline=baseline)
        )
    if own.label not in {s.label for s in specs}:
        specs.append(own)
    return own.label, expand(task.suite(split, controllers=specs), available=available)


def task_jobs(
    task: Task, agents=(), *, bundled: bool = True, available=None, selections=None
) -> list[Job]:
    """All jobs of ``task``'s test split.

    Parameters
    ----------
    task : Task
    agents : iterable of str or Path
        Saved agent directories; those for another env raise :class:`TaskError`.
    bundled : bool
        Also run the bundled reference agents of the task's env (those trained on this
        task where there are any, :func:`bundled_agents`).
    available : callable, optional
        ``available(env_id) -> baseline names`` (default: the baseline registry); the
        task's ``"*"`` becomes these. ``open_loop`` (the score's reference) always runs;
        the task's ``equal_prior`` baselines get ``options={"prior": ...}``, the declared
        prior (:meth:`~vibrogym.tasks.spec.Prior.as_dict`).
    selections : dict, optional
        Baseline -> :class:`~vibrogym.tasks.tuning.Selection` for every tuned baseline
        among the jobs (:func:`vibrogym.tasks.tuning.select`); required when there is one.

    Agents are skipped with a note on stderr when stable-baselines3 is not installed.
    """
    from vibrogym import baselines

    available = baselines.available if available is None else available
    specs = _baselines(task, available, selections)
    specs += _agent_specs(task, agents, bundled, {c.label for c in specs})
    return expand(task.suite(controllers=specs), available=available)


def agent_jobs(task: Task, agents=(), *, bundled: bool = True) -> list[Job]:
    """The agent jobs of ``task``'s test split alone (:func:`task_jobs`' agents, same keys):
    for checking agents before the validation runs that the baselines' jobs wait for."""
    return expand(
        task.suite(controllers=_agent_specs(task, agents, bundled, set())),
        available=lambda env_id: [],
    )


def _agent_specs(task: Task, agents, bundled: bool, taken: set) -> list[ControllerSpec]:
    """Specs of the saved agents (each ``agents`` entry an agent or a submission directory,
    :func:`~vibrogym.agents.submission.agent_dirs`) and, with ``bundled``, the task's
    bundled agents, labelled by their submission (:class:`~vibrogym.agents.submission.Submission`);
    a label in ``taken`` or used by two directories is refused; an agent trained on another
    task gets a note on stderr (:meth:`~vibrogym.tasks.Task.training_note`)."""
    from vibrogym.agents.submission import agent_dirs, is_bundled, submission

    dirs = [(d, False) for a in agents for d in agent_dirs(a)]
    if bundled:
        dirs += [(d, True) for d in bundled_agents(task.env_id, task.training_suite_names)]
    if dirs and importlib.util.find_spec("stable_baselines3") is None:
        print(
            f"note: skipping {len(dirs)} agents: stable-baselines3 is not installed "
            f"(pip install 'vibrogym[rl]')",
            file=sys.stderr,
        )
        dirs = []
    from vibrogym.agents.directory import load_agent

    labels, specs = dict.fromkeys(taken), []
    for d, reference in dirs:
        agent = load_agent(d)
        if agent.env_id != task.env_id:
            raise TaskError(
                f"agent {str(d)!r} was trained on {agent.env_id!r}; task "
                f"{task.name!r} runs {task.env_id!r}"
            )
        who = submission(d, agent.metadata, bundled=reference or is_bundled(d))
        label = who.label
        if label in labels:
            if labels[label] == d.resolve():
                continue
            raise TaskError(
                f"agents {str(labels[label])!r} and {str(d)!r} are both "
                f"{label!r} (one submission, one training seed): give one "
                f"another seed or name (vibrogym train --name)"
            )
        labels[label] = d.resolve()
        note = None if reference else task.training_note(label, who.task)
        if note:
            print(f"note: {note}", file=sys.stderr)
        specs.append(ControllerSpec(label=label, agent=str(d.resolve())))
    return specs
