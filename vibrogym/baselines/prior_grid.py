"""Design grids over a task's declared prior: a parameter range or a union of ranges.

A task's prior (``task.prior.as_dict()``, the ``prior`` option of the equal-prior
baselines) gives each parameter as one interval ``[low, high]`` or, since protocol v2 (the
prior is the training support), a union ``[[low, high], ...]``. The equal-prior designs
(``lqg_robust`` and ``mpc_robust`` over payloads, ``robust_unbalance`` over speeds) evaluate
candidate controllers on design models at grid points of it; a grid over a union never
puts a point in a gap between its intervals (a held-out test value lives there).
"""

from __future__ import annotations

import numpy as np

from vibrogym.errors import ParameterError, check_range

__all__ = ["as_intervals", "union_grid"]


def as_intervals(
    name: str, value, low: float, high: float, unit: str = ""
) -> list[tuple[float, float]]:
    """A range as a list of intervals: ``[lo, hi]``, or a union of disjoint intervals
    ``[[lo, hi], ...]`` in increasing order (a task prior's form), each inside the model's
    validity range ``[low, high]``.

    Raises
    ------
    ParameterError
        Naming ``name`` (and the entry), the value and the allowed range.
    """
    seq = (list, tuple, np.ndarray)
    parts = list(value) if isinstance(value, seq) else None
    if parts and all(isinstance(p, seq) for p in parts):
        parts = [list(p) for p in parts]
    elif parts is not None:
        parts = [parts]
    if not parts or any(len(p) != 2 for p in parts):
        raise ParameterError(
            f"{name} = {value!r} must be [low, high] or a union of "
            f"intervals [[low, high], ...]{f' ({unit})' if unit else ''}"
        )
    names = [name] if len(parts) == 1 else [f"{name}[{i}]" for i in range(len(parts))]
    out = [
        (
            check_range(f"{part}[0]", p[0], low, high, unit),
            check_range(f"{part}[1]", p[1], low, high, unit),
        )
        for part, p in zip(names, parts)
    ]
    if not all(a < b for a, b in out) or any(
        out[i][1] >= out[i + 1][0] for i in range(len(out) - 1)
    ):
        raise ParameterError(
            f"{name} = {value!r}: each interval must be increasing and the "
            f"intervals disjoint, in increasing order"
        )
    return out


def union_grid(name: str, intervals, n: int) -> np.ndarray:
    """``n`` points over a union of intervals: each interval gets its two ends and a share of
    the rest in proportion to its length (largest remainders), evenly spaced; one interval
    gives ``np.linspace(low, high, n)`` exactly.

    Parameters
    ----------
    name : str
        The count's name in errors.
    intervals : sequence of (low, high)
        From :func:`as_intervals`.
    n : int
        Number of points, in ``[2 * len(intervals), 100]``.

    Returns
    -------
    numpy.ndarray
        The points, increasing.
    """
    k = len(intervals)
    n = int(check_range(name, n, 2 * k, 100))
    widths = np.array([b - a for a, b in intervals])
    share = 2 + (n - 2 * k) * widths / widths.sum()
    counts = np.floor(share).astype(int)
    counts[np.argsort(counts - share)[: n - counts.sum()]] += 1
    return np.concatenate([np.linspace(a, b, c) for (a, b), c in zip(intervals, counts)])
