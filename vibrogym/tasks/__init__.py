"""Benchmark tasks (protocol v1): declared env, training distribution, splits, prior.

See :mod:`vibrogym.tasks.spec` for the YAML format, :mod:`vibrogym.tasks.distribution` for
the training distribution, and ``docs/protocol.md`` for what each side may know.
"""

from vibrogym.tasks.distribution import (
    EventSpec,
    Support,
    TrainingDistribution,
    Violation,
    episode_generators,
)
from vibrogym.tasks.spec import (
    PRIMARY_SCORES,
    TASKS_DIR,
    Prior,
    Split,
    Task,
    TaskError,
    available_tasks,
    load_task,
    task_from_dict,
)
from vibrogym.tasks.training import (
    SampledScenarios,
    make_training_env,
    make_training_vec_env,
    training_env_kwargs,
)

__all__ = [
    "PRIMARY_SCORES",
    "TASKS_DIR",
    "EventSpec",
    "Prior",
    "SampledScenarios",
    "Split",
    "Support",
    "Task",
    "TaskError",
    "TrainingDistribution",
    "Violation",
    "available_tasks",
    "episode_generators",
    "load_task",
    "make_training_env",
    "make_training_vec_env",
    "task_from_dict",
    "training_env_kwargs",
]
