"""Evaluation: scenario suites, the results store, the runner and the leaderboard.

* the metrics (``settling_time``, ``modal_amplitude_db``, ``modal_attenuation``, ``rms``,
  ``peak``, ``actuator_stats``, ``lq_cost``, ``stability_margins``, ``episode_metrics``) live
  in :mod:`vibrogym.scoring.metrics`, below the agents that train and check with them; the
  four below are also importable from here, and :mod:`vibrogym.evaluation.metrics` names
  the same module for code written before the move.
* :mod:`~vibrogym.evaluation.suites`: YAML suites (``vibrogym/configs/suites/``) -> jobs.
* :mod:`~vibrogym.evaluation.store`: SQLite results store, resumable.
* :mod:`~vibrogym.evaluation.runner`: ``run_job``, ``run_jobs`` (local processes or Ray).
* :mod:`~vibrogym.evaluation.leaderboard`: Markdown, CSV and HTML tables.

The names below are imported on first use (PEP 562 ``__getattr__``), so importing one
submodule (``vibrogym.evaluation.batched`` for its default batch size, in the CLI's
``--help``) does not import the metrics' scipy.
"""

import importlib

#: Public name -> the module that defines it.
_LAZY = {
    "episode_metrics": "vibrogym.scoring.metrics",
    "modal_amplitude_db": "vibrogym.scoring.metrics",
    "modal_attenuation": "vibrogym.scoring.metrics",
    "settling_time": "vibrogym.scoring.metrics",
    "ResultStore": "vibrogym.evaluation.store",
    "expand": "vibrogym.evaluation.suites",
    "load_suite": "vibrogym.evaluation.suites",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'vibrogym.evaluation' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
