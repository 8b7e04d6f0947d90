"""Evaluation: metrics, scenario suites, the results store, the runner and the leaderboard.

* :mod:`~vibrogym.evaluation.metrics`: ``settling_time``, ``modal_amplitude_db``,
  ``modal_attenuation``, ``rms``, ``peak``, ``actuator_stats``, ``lq_cost``,
  ``stability_margins``, ``episode_metrics``.
* :mod:`~vibrogym.evaluation.suites`: YAML suites (``vibrogym/configs/suites/``) -> jobs.
* :mod:`~vibrogym.evaluation.store`: SQLite results store, resumable.
* :mod:`~vibrogym.evaluation.runner`: ``run_job``, ``run_jobs`` (local processes or Ray).
* :mod:`~vibrogym.evaluation.leaderboard`: Markdown, CSV and HTML tables.
"""

from vibrogym.evaluation.metrics import (
    episode_metrics,
    modal_amplitude_db,
    modal_attenuation,
    settling_time,
)
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import expand, load_suite

__all__ = ["ResultStore", "episode_metrics", "expand", "load_suite", "modal_amplitude_db",
           "modal_attenuation", "settling_time"]
