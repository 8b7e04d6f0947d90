"""Aggregate statistics of benchmark runs: IQM, stratified bootstrap CIs, P(improvement), ranks.

Following Agarwal et al., "Deep reinforcement learning at the edge of the statistical
precipice" (NeurIPS 2021; the ``rliable`` library), every leaderboard row aggregates *runs*
(training seeds x evaluation seeds) with

* the **interquartile mean** (IQM): the mean of the middle 50 % of the scores,
  :func:`scipy.stats.trim_mean` with ``proportiontocut=0.25`` (the function rliable uses);
* a **95 % stratified bootstrap confidence interval** of the IQM from
  :func:`scipy.stats.bootstrap` (percentile method, rliable's default), with one sample per
  stratum (here: a test scenario of the task) and ``paired=False``, so every resample draws
  each stratum's runs from that stratum only, keeping its size;
* the **probability of improvement** over a reference (the task's nominal LQG),
  ``P(X better than Y) + P(X = Y) / 2`` over all pairs of runs, from the Mann-Whitney U
  statistic (:func:`scipy.stats.mannwhitneyu`), averaged over the strata with equal weight
  (rliable's ``probability_of_improvement`` averages over tasks in the same way);
* **ranks** by the IQM, with the rows whose confidence intervals overlap marked as ties.

No bootstrap or rank-sum code is written here: scipy does both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from vibrogym.errors import ParameterError

__all__ = ["Aggregate", "aggregate", "iqm", "iqm_ci", "probability_of_improvement", "rank"]

#: Bootstrap resamples (rliable's default for interval estimates is 2000).
N_RESAMPLES = 2000


def _strata(samples) -> list[np.ndarray]:
    """``samples`` as a list of 1-D float arrays (a mapping's values, or one array)."""
    if isinstance(samples, Mapping):
        samples = list(samples.values())
    elif isinstance(samples, np.ndarray) or (
            isinstance(samples, Sequence) and samples and np.isscalar(samples[0])):
        samples = [samples]
    out = [np.asarray(s, dtype=float).ravel() for s in samples]
    out = [s for s in out if s.size]
    if not out:
        raise ParameterError("scores: no runs to aggregate (every stratum is empty)")
    for s in out:
        if not np.all(np.isfinite(s)):
            raise ParameterError(f"scores: {s!r} holds NaN or inf; score failed runs "
                                 f"with a finite penalty before aggregating")
    return out


def iqm(scores) -> float:
    """Interquartile mean of all runs: :func:`scipy.stats.trim_mean` ``(x, 0.25)``.

    ``scores``: an array, a list of arrays (strata) or a mapping stratum -> array; the
    strata are pooled. With ``n`` runs, ``int(0.25 n)`` are cut from each end (scipy's
    convention): the IQM of 1..8 is 4.5, of 1..10 it is 5.5.
    """
    return float(stats.trim_mean(np.concatenate(_strata(scores)), 0.25))


def iqm_ci(scores, confidence: float = 0.95, n_resamples: int = N_RESAMPLES,
           seed: int = 0) -> tuple[float, float, float]:
    """IQM and its stratified bootstrap confidence interval.

    Parameters
    ----------
    scores : array_like, list of array_like, or mapping
        The runs, grouped in strata (e.g. one array per test scenario).
    confidence : float
        Confidence level of the interval (default 0.95).
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Seed of the resampling generator (results are reproducible).

    Returns
    -------
    (iqm, low, high) : tuple of float
        ``low``/``high`` are NaN when no stratum has two runs (nothing to resample); a
        stratum with a single run is kept fixed in every resample.

    Notes
    -----
    :func:`scipy.stats.bootstrap` with one sample per stratum and ``paired=False`` draws
    each stratum independently with replacement at its own size: the stratified bootstrap.
    """
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence = {confidence!r} is outside the allowed range (0, 1)")
    strata = _strata(scores)
    point = float(stats.trim_mean(np.concatenate(strata), 0.25))
    varied = [s for s in strata if s.size >= 2]
    fixed = np.concatenate([s for s in strata if s.size < 2] or [np.zeros(0)])
    if not varied:
        return point, math.nan, math.nan

    def statistic(*resampled, axis=-1):
        shape = resampled[0].shape[:-1]
        const = np.broadcast_to(fixed, shape + fixed.shape)
        return stats.trim_mean(np.concatenate([*resampled, const], axis=-1), 0.25, axis=-1)

    res = stats.bootstrap(tuple(varied), statistic, n_resamples=int(n_resamples),
                          confidence_level=confidence, method="percentile", paired=False,
                          vectorized=True, rng=np.random.default_rng(seed))
    ci = res.confidence_interval
    return point, float(ci.low), float(ci.high)


def probability_of_improvement(x, y, lower_is_better: bool = True) -> float:
    """``P(X better than Y) + P(X = Y) / 2`` over runs, averaged over common strata.

    Parameters
    ----------
    x, y : mapping stratum -> array_like, or array_like
        Runs of the candidate and of the reference (e.g. the nominal LQG); mappings are
        matched by key (strata present in both), arrays form one stratum.
    lower_is_better : bool
        True for costs (the default): "better" means a smaller score.

    Returns
    -------
    float in [0, 1]
        0.5 means no difference. Per stratum it is ``U / (n m)``, the Mann-Whitney U
        statistic of :func:`scipy.stats.mannwhitneyu` for the samples ``(y, x)`` (costs) or
        ``(x, y)`` (rewards). NaN if no stratum is common.
    """
    if not isinstance(x, Mapping):
        x, y = {0: x}, {0: y}
    values = []
    for key in x:
        if key not in y:
            continue
        a = np.asarray(x[key], dtype=float).ravel()
        b = np.asarray(y[key], dtype=float).ravel()
        if not a.size or not b.size:
            continue
        first, second = (b, a) if lower_is_better else (a, b)
        u = stats.mannwhitneyu(first, second, alternative="two-sided").statistic
        values.append(float(u) / (a.size * b.size))
    return float(np.mean(values)) if values else math.nan


@dataclass(frozen=True)
class Aggregate:
    """One row's statistics: ``iqm``, CI ``low``/``high``, the run count ``n_runs``."""

    iqm: float
    low: float
    high: float
    n_runs: int

    def overlaps(self, other: Aggregate) -> bool:
        """True if the two confidence intervals share a point (NaN CIs: a point interval)."""
        a_lo, a_hi = _interval(self)
        b_lo, b_hi = _interval(other)
        return a_lo <= b_hi and b_lo <= a_hi


def _interval(a: Aggregate) -> tuple[float, float]:
    if math.isnan(a.low) or math.isnan(a.high):
        return a.iqm, a.iqm
    return a.low, a.high


def aggregate(scores, confidence: float = 0.95, n_resamples: int = N_RESAMPLES,
              seed: int = 0) -> Aggregate:
    """:func:`iqm_ci` of ``scores`` as an :class:`Aggregate`."""
    point, low, high = iqm_ci(scores, confidence, n_resamples, seed)
    return Aggregate(point, low, high, int(sum(s.size for s in _strata(scores))))


def rank(rows: Mapping[str, Aggregate], lower_is_better: bool = True
         ) -> list[tuple[str, int, tuple[int, ...]]]:
    """Rank rows by IQM; mark ties by overlapping confidence intervals.

    Returns
    -------
    list of (name, rank, tied_with)
        Sorted best first; ``rank`` is the 1-based position (equal IQMs share the lower
        rank), ``tied_with`` the ranks of the other rows whose CI overlaps this row's.
    """
    sign = 1.0 if lower_is_better else -1.0
    order = sorted(rows, key=lambda n: (sign * rows[n].iqm, n))
    ranks, prev = {}, None
    for i, name in enumerate(order):
        ranks[name] = ranks[prev] if prev is not None and rows[name].iqm == rows[prev].iqm \
            else i + 1
        prev = name
    out = []
    for name in order:
        tied = tuple(sorted({ranks[o] for o in order
                             if o != name and rows[name].overlaps(rows[o])}))
        out.append((name, ranks[name], tied))
    return out
