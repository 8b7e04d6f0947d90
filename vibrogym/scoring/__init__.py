"""Scoring: the benchmark's metrics of sampled signals and of played episodes.

* :mod:`~vibrogym.scoring.metrics`: ``settling_time``, ``modal_amplitude_db``,
  ``modal_attenuation``, ``rms``, ``peak``, ``actuator_stats``, ``lq_cost``,
  ``stability_margins``, ``episode_metrics`` (plain arrays in, numpy/scipy only).
* :mod:`~vibrogym.scoring.episode`: ``scored_signals``, ``score_episode``: the metrics of
  one played episode (:class:`vibrogym.rollout.Episode`) from the signals its env's
  ``evaluation_hints`` name.

One definition for every scorer: the benchmark runner (:mod:`vibrogym.evaluation.runner`),
training's periodic evaluations and checkpoint selection (:mod:`vibrogym.agents.train`,
:mod:`vibrogym.agents.validation`) and the agents' long-horizon check
(:mod:`vibrogym.agents.checks`). It sits below ``agents`` and ``evaluation`` (see
``docs/contributing.md``) and imports nothing of the package but :mod:`vibrogym.errors`.
Nothing is imported here, so importing one submodule does not import the other's scipy.
"""
