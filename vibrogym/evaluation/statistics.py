"""Aggregate statistics of benchmark runs: IQM, bootstrap CIs, P(improvement), ranks.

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

**By training seed** (protocol v2). The runs of a learned row are not independent: every run
of one training seed is played by the same trained agent, so the seed is the unit of
replication. :func:`hierarchical_iqm_ci` resamples at both levels (Davison & Hinkley 1997,
section 3.8; Saravanan et al. 2020): training seeds with replacement (one draw shared by
every scenario: one agent plays them all), then each drawn seed's runs with replacement
within each scenario, the IQM of the pooled resample as above. With a single training
seed (a deterministic classical design) it is the stratified bootstrap over runs of
:func:`iqm_ci`, the same statistic. :func:`seed_probability_of_improvement` compares the
seeds' mean scores per scenario instead of single runs.

The run-level bootstrap and the rank-sum come from scipy. The two-level bootstrap is drawn
here with numpy: :func:`scipy.stats.bootstrap` resamples each sample's observations
independently and has no notion of a draw at one level selecting the groups resampled at
the next.

References
----------
.. [1] R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare, "Deep
   reinforcement learning at the edge of the statistical precipice", NeurIPS 2021.
.. [2] A. C. Davison, D. V. Hinkley, *Bootstrap Methods and their Application*, Cambridge
   University Press, 1997, section 3.8 (hierarchical data).
.. [3] V. Saravanan, G. J. Berman, S. J. Sober, "Application of the hierarchical bootstrap
   to multi-level data in neuroscience", Neurons, Behavior, Data analysis, and Theory 3(5),
   2020.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from vibrogym.errors import ParameterError

__all__ = [
    "Aggregate",
    "aggregate",
    "few_seeds_factor",
    "hierarchical_aggregate",
    "hierarchical_iqm_ci",
    "iqm",
    "iqm_ci",
    "probability_of_improvement",
    "rank",
    "seed_means",
    "seed_probability_of_improvement",
]

#: Bootstrap resamples (rliable's default for interval estimates is 2000).
N_RESAMPLES = 2000


def _strata(samples) -> list[np.ndarray]:
    """``samples`` as a list of 1-D float arrays (a mapping's values, or one array)."""
    if isinstance(samples, Mapping):
        samples = list(samples.values())
    elif isinstance(samples, np.ndarray) or (
        isinstance(samples, Sequence) and samples and np.isscalar(samples[0])
    ):
        samples = [samples]
    out = [_finite("scores", s) for s in samples]
    out = [s for s in out if s.size]
    if not out:
        raise ParameterError("scores: no runs to aggregate (every stratum is empty)")
    return out


def _finite(name: str, values) -> np.ndarray:
    """``values`` as a 1-D float array; a :class:`ParameterError` naming ``name`` if any
    value is NaN or inf."""
    a = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(a)):
        raise ParameterError(
            f"{name}: {a!r} holds NaN or inf; score failed runs with a "
            f"finite penalty before aggregating"
        )
    return a


def _check_confidence(confidence: float) -> None:
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence = {confidence!r} is outside the allowed range (0, 1)")


def iqm(scores) -> float:
    """Interquartile mean of all runs: :func:`scipy.stats.trim_mean` ``(x, 0.25)``.

    ``scores``: an array, a list of arrays (strata) or a mapping stratum -> array; the
    strata are pooled. With ``n`` runs, ``int(0.25 n)`` are cut from each end (scipy's
    convention): the IQM of 1..8 is 4.5, of 1..10 it is 5.5.
    """
    return float(stats.trim_mean(np.concatenate(_strata(scores)), 0.25))


def iqm_ci(
    scores, confidence: float = 0.95, n_resamples: int = N_RESAMPLES, seed: int = 0
) -> tuple[float, float, float]:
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
    _check_confidence(confidence)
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

    res = stats.bootstrap(
        tuple(varied),
        statistic,
        n_resamples=int(n_resamples),
        confidence_level=confidence,
        method="percentile",
        paired=False,
        vectorized=True,
        rng=np.random.default_rng(seed),
    )
    ci = res.confidence_interval
    return point, float(ci.low), float(ci.high)


#: Scores within this relative distance of each other are equal for ranking and for the
#: probability of improvement: two designs
#: that compute the same loop (the beam's MPC with no active constraint and its LQG) differ
#: only by rounding, which the runner does not fix (a batched and a per-episode run differ
#: by up to 2.4e-9 on the test splits' selected rows, docs/performance.md); far below any
#: difference the CIs resolve.
IQM_TIE_RTOL = 1e-8


def _rounding_ties(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a`` with each entry within :data:`IQM_TIE_RTOL` of an entry of ``b`` replaced by
    that entry (so that rounding-level differences count as ties)."""
    close = np.isclose(a[:, None], b[None, :], rtol=IQM_TIE_RTOL, atol=0.0)
    return np.where(close.any(axis=1), b[close.argmax(axis=1)], a)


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
        ``(x, y)`` (rewards), with scores equal to rounding (:data:`IQM_TIE_RTOL`) counted
        as ties. NaN if no stratum is common.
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
        a = _rounding_ties(a, b)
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

    @property
    def interval(self) -> tuple[float, float]:
        """``(low, high)``; the point ``(iqm, iqm)`` where there is no CI (NaN limits)."""
        if math.isnan(self.low) or math.isnan(self.high):
            return self.iqm, self.iqm
        return self.low, self.high

    def overlaps(self, other: Aggregate) -> bool:
        """True if the two confidence intervals share a point (NaN CIs: a point interval)."""
        a_lo, a_hi = self.interval
        b_lo, b_hi = other.interval
        return a_lo <= b_hi and b_lo <= a_hi


def aggregate(
    scores, confidence: float = 0.95, n_resamples: int = N_RESAMPLES, seed: int = 0
) -> Aggregate:
    """:func:`iqm_ci` of ``scores`` as an :class:`Aggregate`."""
    point, low, high = iqm_ci(scores, confidence, n_resamples, seed)
    return Aggregate(point, low, high, int(sum(s.size for s in _strata(scores))))


def _by_seed(runs) -> tuple[list, dict[object, list[np.ndarray]]]:
    """``runs`` (``{scenario: {training seed: runs}}``) checked: the training seeds with at
    least one run (sorted by ``repr``) and per scenario one array per seed (empty where a
    seed has no run of that scenario)."""
    if not isinstance(runs, Mapping) or not all(isinstance(v, Mapping) for v in runs.values()):
        raise ParameterError(
            f"runs: {type(runs).__name__} is not a mapping scenario -> "
            f"{{training seed: array of runs}}"
        )
    table = {
        sc: {k: _finite(f"runs[{sc!r}][{k!r}]", v) for k, v in per.items()}
        for sc, per in runs.items()
    }
    seeds = sorted({k for per in table.values() for k, v in per.items() if v.size}, key=repr)
    if not seeds:
        raise ParameterError("runs: no runs to aggregate (every training seed is empty)")
    return seeds, {sc: [per.get(k, np.zeros(0)) for k in seeds] for sc, per in table.items()}


def hierarchical_iqm_ci(
    runs: Mapping, confidence: float = 0.95, n_resamples: int = N_RESAMPLES, seed: int = 0
) -> tuple[float, float, float]:
    """IQM of all runs and its two-level (training seed, then run) bootstrap CI.

    Parameters
    ----------
    runs : mapping scenario -> mapping training seed -> array_like
        Each training seed's runs (evaluation seeds) of each test scenario. A seed may miss
        a scenario (a failed job): it then adds no run there when drawn.
    confidence : float
        Confidence level of the interval, in (0, 1) (default 0.95).
    n_resamples : int
        Bootstrap resamples, at least 1 (default 2000, rliable's).
    seed : int
        Seed of the resampling generator (results are reproducible).

    Returns
    -------
    (iqm, low, high) : tuple of float
        ``iqm``: :func:`scipy.stats.trim_mean` ``(pooled runs, 0.25)``, as :func:`iqm`.
        ``low``/``high``: the percentile interval of the resampled IQMs, widened about
        the point by :func:`few_seeds_factor` (1 for one seed); NaN when there is a single
        training seed and no scenario has two runs (nothing to resample).

    Notes
    -----
    Each resample draws ``K`` of the ``K`` training seeds with replacement, one draw shared
    by every scenario (the same trained agent plays all of them); then, in every scenario,
    each drawn seed's ``n`` runs of that scenario are drawn with replacement, ``n`` of them
    (stratified by scenario: with equal run counts per seed a scenario keeps its run
    count). The resampled runs are pooled and their IQM taken. This is the hierarchical
    bootstrap of [1]_ (section 3.8, resampling both stages with replacement) and [2]_; the
    between-seed spread enters the interval, which a bootstrap over runs alone misses when
    the seed effect dominates.

    With ``K = 1`` the seed draw is void and each scenario's runs are drawn with
    replacement at their own size: the stratified bootstrap of :func:`iqm_ci` (same
    statistic, its own random stream, so equal within Monte Carlo error).

    Few seeds make any plug-in interval short: where the seed effect dominates, the
    percentile interval is about ``mean +- z s sqrt((K-1)/K) / sqrt(K)`` and covers
    ``P(|t_{K-1}| < z sqrt((K-1)/K))``, 0.85 for ``K = 5`` and 0.93 for ``K = 20`` at a
    nominal 0.95; the interval returned is therefore widened about the point by
    :func:`few_seeds_factor`, which brings both to nominal (``tests/test_statistics.py``
    measures all three); a bootstrap over runs alone covers about 0.4 there.

    The draws are vectorised: per scenario an ``(n_resamples, K, n_max)`` array of run
    indices, positions past a drawn seed's run count set to NaN, and
    :func:`scipy.stats.trim_mean` with ``nan_policy="omit"`` over the pooled resample.
    Hand-written because :func:`scipy.stats.bootstrap` resamples each sample on its own
    and cannot let the draw of seeds choose which runs are resampled next.

    References
    ----------
    .. [1] A. C. Davison, D. V. Hinkley, *Bootstrap Methods and their Application*,
       Cambridge University Press, 1997, section 3.8.
    .. [2] V. Saravanan, G. J. Berman, S. J. Sober, "Application of the hierarchical
       bootstrap to multi-level data in neuroscience", NBDT 3(5), 2020.
    """
    _check_confidence(confidence)
    if int(n_resamples) < 1:
        raise ParameterError(f"n_resamples = {n_resamples!r} is outside the allowed range [1, inf)")
    seeds, table = _by_seed(runs)
    pooled = np.concatenate([a for arrays in table.values() for a in arrays])
    point = float(stats.trim_mean(pooled, 0.25))
    k, b = len(seeds), int(n_resamples)
    if k == 1 and all(arrays[0].size < 2 for arrays in table.values()):
        return point, math.nan, math.nan
    rng = np.random.default_rng(seed)
    drawn = rng.integers(k, size=(b, k))  # one draw of training seeds for every scenario
    parts = []
    for arrays in table.values():
        n = np.array([a.size for a in arrays])
        width = int(n.max())
        if width == 0:
            continue
        padded = np.full((k, width), math.nan)
        for i, a in enumerate(arrays):
            padded[i, : a.size] = a
        m = n[drawn][..., None]  # (b, k, 1): runs of each drawn seed in this scenario
        pick = rng.integers(np.maximum(m, 1), size=(b, k, width))
        values = padded[drawn[..., None], pick]
        values[np.arange(width) >= m] = math.nan
        parts.append(values.reshape(b, -1))
    boot = stats.trim_mean(np.concatenate(parts, axis=1), 0.25, axis=-1, nan_policy="omit")
    low, high = np.percentile(boot, [50 * (1 - confidence), 50 * (1 + confidence)])
    c = few_seeds_factor(k, confidence)
    return point, float(point - c * (point - low)), float(point + c * (high - point))


def few_seeds_factor(n_seeds: int, confidence: float = 0.95) -> float:
    """Widening of the percentile interval for ``n_seeds`` training seeds (clusters).

    ``sqrt(K / (K - 1)) * t_{K-1}(q) / z(q)`` with ``q = (1 + confidence) / 2``: the
    percentile bootstrap over ``K`` clusters estimates the spread of a mean with the
    plug-in variance (a factor ``(K - 1) / K`` short) and uses normal quantiles where the
    studentised mean of ``K`` clusters has ``K - 1`` degrees of freedom; this is the
    few-clusters correction of [1]_ (section VI: ``G / (G - 1)`` scaling and ``T(G - 1)``
    critical values). 1 for one seed (a classical design: no seed level to resample).
    5 seeds at 95 %: 1.58, restoring nominal coverage where the seed effect dominates
    (``tests/test_statistics.py``: 0.85 without it).

    References
    ----------
    .. [1] A. C. Cameron, D. L. Miller, "A Practitioner's Guide to Cluster-Robust
       Inference", Journal of Human Resources 50(2), 317-372, 2015.
    """
    k = int(n_seeds)
    if k < 2:
        return 1.0
    q = 0.5 * (1.0 + confidence)
    return float(math.sqrt(k / (k - 1)) * stats.t.ppf(q, k - 1) / stats.norm.ppf(q))


def hierarchical_aggregate(
    runs: Mapping, confidence: float = 0.95, n_resamples: int = N_RESAMPLES, seed: int = 0
) -> Aggregate:
    """:func:`hierarchical_iqm_ci` of ``runs`` (``{scenario: {training seed: runs}}``) as
    an :class:`Aggregate` (``n_runs``: all runs of all seeds)."""
    point, low, high = hierarchical_iqm_ci(runs, confidence, n_resamples, seed)
    _, table = _by_seed(runs)
    return Aggregate(
        point, low, high, int(sum(a.size for arrays in table.values() for a in arrays))
    )


def seed_means(runs: Mapping) -> dict[object, np.ndarray]:
    """Per scenario, the mean score of each training seed over its runs of that scenario:
    ``{scenario: {seed: runs}}`` -> ``{scenario: array of seed means}`` (seeds without a
    run of the scenario left out, scenarios without any run too)."""
    _, table = _by_seed(runs)
    out = {sc: np.array([a.mean() for a in arrays if a.size]) for sc, arrays in table.items()}
    return {sc: v for sc, v in out.items() if v.size}


def seed_probability_of_improvement(x: Mapping, y: Mapping, lower_is_better: bool = True) -> float:
    """:func:`probability_of_improvement` at the level of training seeds.

    Parameters
    ----------
    x, y : mapping scenario -> mapping training seed -> array_like
        Runs of the candidate and of the reference, as for :func:`hierarchical_iqm_ci`.
    lower_is_better : bool
        True for costs (the default).

    Returns
    -------
    float in [0, 1]
        Per scenario, ``P(X better than Y) + P(X = Y) / 2`` over all pairs of *seed-level*
        values (each seed's mean over its runs, :func:`seed_means`), from the Mann-Whitney
        U statistic; averaged over the scenarios both have, with equal weight. Against a
        one-seed reference (a deterministic classical design) it is, per scenario, the
        fraction of the candidate's seeds whose mean is better than the reference's mean
        (ties counting half). NaN if no scenario is common.
    """
    return probability_of_improvement(seed_means(x), seed_means(y), lower_is_better)


def rank(
    rows: Mapping[str, Aggregate], lower_is_better: bool = True
) -> list[tuple[str, int, tuple[int, ...]]]:
    """Rank rows by IQM; mark ties by overlapping confidence intervals.

    Returns
    -------
    list of (name, rank, tied_with)
        Sorted best first; ``rank`` is the 1-based position (IQMs equal within
        :data:`IQM_TIE_RTOL` of the group's best share its rank and are listed by name),
        ``tied_with`` the ranks of the other rows whose CI overlaps this row's.
    """
    sign = 1.0 if lower_is_better else -1.0
    groups: list[list[str]] = []
    for name in sorted(rows, key=lambda n: (sign * rows[n].iqm, n)):
        head = rows[groups[-1][0]].iqm if groups else None
        if head is not None and (
            rows[name].iqm == head or abs(rows[name].iqm - head) <= IQM_TIE_RTOL * abs(head)
        ):
            groups[-1].append(name)
        else:
            groups.append([name])
    order: list[str] = []
    ranks: dict[str, int] = {}
    for group in groups:
        first = len(order) + 1
        for name in sorted(group):
            ranks[name] = first
            order.append(name)
    out = []
    for name in order:
        tied = tuple(
            sorted({ranks[o] for o in order if o != name and rows[name].overlaps(rows[o])})
        )
        out.append((name, ranks[name], tied))
    return out
