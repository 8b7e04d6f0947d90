"""Evaluation: metrics, scenario suites, the results store, the runner and the leaderboard.

* :mod:`~vibrogym.evaluation.metrics`: ``settling_time``, ``modal_amplitude_db``,
  ``modal_attenuation``, ``rms``, ``peak``, ``actuator_stats``, ``lq_cost``,
  ``stability_margins``, ``episode_metrics``.
* :mod:`~vibrogym.evaluation.suites`: YAML suites (``vibrogym/configs/suites/``) -> jobs.
* :mod:`~vibrogym.evaluation.store`: SQLite results store, resumable.
* :mod:`~vibrogym.evaluation.runner`: ``run_job``, ``run_jobs`` (local processes or Ray).
* :mod:`~vibrogym.evaluation.leaderboard`: Markdown, CSV and HTML tables.

The names below are imported on first use (PEP 562 ``__getattr__``), so importing one
submodule (``vibrogym.evaluation.batched`` for its default batch size, in the CLI's
``--help``) does not import the metrics' scipy.
"""

import importlib

#: Public name -> the submodule that defines it.
_LAZY = {"episode_metrics": "metrics", "modal_amplitude_db": "metrics",
         "modal_attenuation": "metrics", "settling_time": "metrics", "ResultStore": "store",
         "expand": "suites", "load_suite": "suites"}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f"vibrogym.evaluation.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'vibrogym.evaluation' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
