"""Checkpoint selection on a task's *validation* split (protocol v1, ``docs/protocol.md``).

The rule (written down in ``docs/agents.md``): every ``eval_freq`` env steps of a
``vibrogym train --task NAME`` run, the current policy -- exactly as it would be shipped
(normalisation frozen, deterministic, its at-rest output folded away when the run folds
it) -- plays every validation run of the task (each validation scenario x each validation
seed, :attr:`vibrogym.tasks.Task.validation`; never a test scenario), and its
**validation score** is the *mean* over those runs of the task's primary score
(``cost_ratio``: LQ cost over the open loop's on the same scenario and seed). The mean, not
the IQM: a checkpoint that diverges on a few validation runs must not be selected. The
lowest score wins; ties go to the earlier checkpoint. That checkpoint's weights and
normalisation statistics are the ones saved (:func:`vibrogym.agents.train.train`).

The runs are played in lockstep (one batched policy call per step for all of them) on
single envs made exactly like the bench runner's (:func:`vibrogym.evaluation.runner.make_env`:
the task's env kwargs, its episode length and the agent's observation kwargs), so a
validation score is what ``bench`` would give on the validation split.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from vibrogym.errors import ParameterError
from vibrogym.scoring.metrics import lq_cost

__all__ = [
    "CURVE_FILE",
    "SELECTION_RULE",
    "ValidationSet",
    "curve_point",
    "play_lockstep",
    "split_runs",
    "validation_runs",
    "write_learning_curve",
]

#: ``learning_curve.json``: the validation curve of a task run, shipped with the agent.
CURVE_FILE = "learning_curve.json"
#: The checkpoint-selection rule, stored with the agent.
SELECTION_RULE = (
    "lowest mean primary score over the task's validation runs (scenarios x "
    "seeds), policy as shipped; ties: the earlier step"
)


class ValidatedTask(Protocol):
    """What a :class:`ValidationSet` reads of its task (a :class:`vibrogym.tasks.Task`,
    passed in rather than imported: the tasks layer sits above the agents)."""

    @property
    def name(self) -> str: ...
    @property
    def env_id(self) -> str: ...
    @property
    def primary_score(self) -> str: ...
    @property
    def suite_name(self) -> str: ...
    @property
    def validation(self) -> Any: ...
    @property
    def test(self) -> Any: ...


def split_runs(task: ValidatedTask, split: str = "validation") -> list[tuple[str, dict, int]]:
    """``(scenario name, reset options, seed)`` of every run of ``task``'s ``split``
    (``"validation"``, the only one training looks at, or ``"test"``, for scoring)."""
    if split not in ("validation", "test"):
        raise ParameterError(f"split = {split!r} is not one of ['validation', 'test']")
    sp = task.validation if split == "validation" else task.test
    return [(sc.name, dict(sc.options), int(seed)) for sc in sp.scenarios for seed in sp.seeds]


def validation_runs(task: ValidatedTask) -> list[tuple[str, dict, int]]:
    """``(scenario name, reset options, seed)`` of every validation run of ``task``."""
    return split_runs(task, "validation")


def play_lockstep(
    envs: list,
    runs: list[tuple[str, dict, int]],
    act: Callable[[np.ndarray], np.ndarray],
    failed: np.ndarray | None = None,
) -> np.ndarray:
    """LQ cost of each run, played in lockstep: ``act`` maps the stacked observations of
    all runs (``(n_runs, *obs_shape)``) to their actions.

    ``envs[i]`` plays ``runs[i]`` (``reset(seed=..., options=...)``). A run that terminates
    (AMB touchdown) stops, its cost including the env's failure penalty as in the runner;
    its row keeps its last observation (so a recurrent policy's rows stay aligned) and its
    actions are ignored. ``failed`` (a bool array, one entry per run), when given, is set
    where a run ended by termination (a physical failure) rather than by its time limit.
    """
    obs = [env.reset(seed=seed, options=opts)[0] for env, (_, opts, seed) in zip(envs, runs)]
    rewards: list[list[float]] = [[] for _ in runs]
    alive = np.ones(len(runs), dtype=bool)
    while alive.any():
        actions = np.asarray(act(np.stack(obs)))
        for i in np.flatnonzero(alive):
            obs[i], r, term, trunc, _ = envs[i].step(actions[i])
            rewards[i].append(r)
            alive[i] = not (term or trunc)
            if failed is not None and term:
                failed[i] = True
    return np.array([lq_cost(r) for r in rewards])


@dataclasses.dataclass
class ValidationSet:
    """The validation runs of a task with their open-loop costs (computed once).

    Parameters
    ----------
    task : :class:`vibrogym.tasks.Task`
    env_kwargs : the keyword arguments of the env the agent plays (the task's, its episode
        length and the agent's observation kwargs, :func:`vibrogym.tasks.training_env_kwargs`).
    split : ``"validation"`` (training's selection; the default) or ``"test"`` (the same
        scoring of the held-out split, for reports after training).
    """

    task: ValidatedTask
    env_kwargs: dict
    split: str = "validation"

    def __post_init__(self):
        import vibrogym  # noqa: F401  (registers the envs)

        if self.task.primary_score not in ("cost_ratio", "lq_cost"):
            raise ParameterError(
                f"task {self.task.name!r}: primary_score = "
                f"{self.task.primary_score!r} has no validation rule"
            )
        self.runs = split_runs(self.task, self.split)
        self.envs = [gym.make(self.task.env_id, **self.env_kwargs) for _ in self.runs]
        shape = self.envs[0].action_space.shape
        if shape is None:
            raise ParameterError(
                f"{self.task.env_id}: the action space {self.envs[0].action_space} has no shape"
            )
        self.open_loop = play_lockstep(self.envs, self.runs, lambda o: np.zeros((len(o), *shape)))

    def costs(self, controller, failed: np.ndarray | None = None) -> np.ndarray:
        """LQ cost of each validation run of a batch-capable controller (``act`` on a batch;
        reset once for the whole batch, as a recurrent policy's state is per batch row);
        ``failed``: see :func:`play_lockstep`."""
        controller.reset(None)
        return play_lockstep(self.envs, self.runs, controller.act, failed)

    def score(self, controller, failed: np.ndarray | None = None) -> tuple[float, np.ndarray]:
        """``(validation score, per-run primary scores)``: the mean of the task's primary
        score over the validation runs (see the module docstring; lower is better);
        ``failed``: see :func:`play_lockstep`."""
        return self.score_costs(self.costs(controller, failed))

    def score_costs(self, costs: np.ndarray) -> tuple[float, np.ndarray]:
        """:meth:`score` of the LQ costs of the validation runs (the rule, in one place)."""
        per_run = costs / self.open_loop if self.task.primary_score == "cost_ratio" else costs
        return float(np.mean(per_run)), per_run

    def close(self) -> None:
        for env in self.envs:
            env.close()


def curve_point(step: int, score: float, per_run, wall_s: float) -> dict:
    """One point of a learning curve: the validation ``score`` after ``step`` env steps, the
    per-run primary scores and the training wall time so far (s)."""
    return {
        "step": int(step),
        "validation_score": float(score),
        "per_run": [round(float(x), 6) for x in per_run],
        "wall_s": round(float(wall_s), 1),
    }


def write_learning_curve(
    out, validation: ValidationSet, selected_step: int, points: list[dict]
) -> None:
    """Write ``out/learning_curve.json`` (:data:`CURVE_FILE`): the task, the rule, the
    validation runs with their open-loop costs, the selected step and the points
    (:func:`curve_point`), read by the HTML board and ``benchmarks/plot_learning_curves.py``.

    Parameters
    ----------
    out : the agent directory (a path).
    validation : the :class:`ValidationSet` the points were scored on.
    selected_step : the env step of the shipped checkpoint.
    points : the curve, in training order.
    """
    curve = {
        "task": validation.task.suite_name,
        "rule": SELECTION_RULE,
        "runs": [[name, seed] for name, _, seed in validation.runs],
        "open_loop_cost": validation.open_loop.round(6).tolist(),
        "selected_step": int(selected_step),
        "points": points,
    }
    (Path(out) / CURVE_FILE).write_text(json.dumps(curve, indent=1) + "\n", encoding="utf-8")
