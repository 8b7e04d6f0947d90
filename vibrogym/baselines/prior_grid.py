"""Design grids over a task's declared prior: a parameter range or a union of ranges.

A task's prior (``task.prior.as_dict()``, the ``prior`` option of the equal-prior
baselines) gives each parameter as one interval ``[low, high]`` or, since protocol v2 (the
prior is the training support), a union ``[[low, high], ...]``. The equal-prior designs
evaluate candidate controllers on design models at grid points of it; a grid over a union
never puts a point in a gap between its intervals (a held-out test value lives there).
"""

from __future__ import annotations

import numpy as np

from vibrogym.errors import ParameterError, check_int, check_range

__all__ = ["as_intervals", "union_grid"]


def as_intervals(name: str, value, low: float, high: float, unit: str = ""
                 ) -> tuple[tuple[float, float], ...]:
    """``[lo, hi]`` or ``[[lo, hi], ...]`` as sorted intervals, each checked to lie in
    ``[low, high]`` (the model's validity range) with ``lo <= hi``.

    Raises
    ------
    ParameterError
        Naming ``name``, the value and the allowed range.
    """
    v = list(value) if isinstance(value, (list, tuple)) else value
    if isinstance(v, list) and len(v) == 2 and not isinstance(v[0], (list, tuple)):
        v = [v]
    if not isinstance(v, list) or not v or not all(
            isinstance(iv, (list, tuple)) and len(iv) == 2 for iv in v):
        raise ParameterError(f"{name} = {value!r} is not an interval [low, high] or a list "
                             f"of intervals")
    out = []
    for j, (a, b) in enumerate(v):
        a = check_range(f"{name}[{j}][0]", a, low, high, unit)
        b = check_range(f"{name}[{j}][1]", b, low, high, unit)
        if a > b:
            raise ParameterError(f"{name}[{j}] = {[a, b]!r} must have low <= high")
        out.append((a, b))
    return tuple(sorted(out))


def union_grid(name: str, intervals, n: int) -> np.ndarray:
    """``n`` points over a union of intervals: both ends of every interval, the rest
    spread in proportion to the intervals' widths (a point interval gets its one point).

    Parameters
    ----------
    name : str
        The count's name in errors.
    intervals : sequence of (low, high)
        Sorted, from :func:`as_intervals`.
    n : int
        Number of points; at least two per interval of non-zero width.

    Returns
    -------
    numpy.ndarray
        Sorted grid points; one interval gives ``np.linspace(low, high, n)``.
    """
    widths = np.array([b - a for a, b in intervals], dtype=float)
    ends = np.where(widths > 0, 2, 1)
    n = check_int(name, n, int(ends.sum()), 1000)
    extra = n - int(ends.sum())
    share = np.zeros(len(intervals), dtype=int)
    if extra and widths.sum() > 0:
        raw = extra * widths / widths.sum()
        share = np.floor(raw).astype(int)
        # largest remainders get the points left over (deterministic: earlier on ties)
        for j in np.argsort(-(raw - share), kind="stable")[:extra - share.sum()]:
            share[j] += 1
    pts = [np.linspace(a, b, k + e) if b > a else np.array([a])
           for (a, b), k, e in zip(intervals, share, ends)]
    return np.concatenate(pts)
