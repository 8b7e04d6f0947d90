"""Competitive clustering and an LVQ1 classifier (small numpy implementations).

The inverted-L paper (Kumar, Singh & Chandrawat, sec. 4) clusters the 160 systems by their
first two natural frequencies with an unsupervised competitive network and classifies
measured frequencies online with an LVQ network trained by MATLAB's ``newlvq``/``trainlvq``.
Neither is in scipy or scikit-learn in this form (scikit-learn has no LVQ), and both are a
few lines, so they are written here.

* :func:`competitive_clustering`: winner-take-all (Kohonen) competitive learning, then the
  class centres are moved to the least-squares optimum of their members (the mean, which
  minimises the sum of squared frequency differences, as the paper asks) and members are
  reassigned until nothing changes (Lloyd iterations). Deterministic for a given seed.
* :class:`LVQ1`: a competitive layer of prototype vectors and a linear layer that maps each
  prototype to its class (Kohonen's LVQ1: the winning prototype moves towards a correctly
  classified sample and away from a wrongly classified one).

Features are used in their own units (Hz here), as in the paper; no rescaling.
"""

from __future__ import annotations

import numpy as np

from vibrogym.errors import ParameterError, ShapeError, check_range

__all__ = ["competitive_clustering", "LVQ1"]


def _features(X) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] < 1:
        raise ShapeError(f"X must have shape (n_samples, n_features), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ParameterError("X contains NaN or inf")
    return X


def _nearest(X: np.ndarray, W: np.ndarray) -> np.ndarray:
    return np.argmin(((X[:, None, :] - W[None, :, :]) ** 2).sum(axis=2), axis=1)


def competitive_clustering(
    X,
    n_clusters: int,
    *,
    seed: int = 0,
    epochs: int = 30,
    learning_rate: float = 0.1,
    max_lloyd: int = 100,
):
    """Cluster ``X`` into ``n_clusters`` classes by competitive learning.

    Parameters
    ----------
    X : (n_samples, n_features) array.
    n_clusters : 1 <= N <= number of distinct samples.
    seed : random seed (initial prototypes and sample order).
    epochs : passes of winner-take-all learning; the rate decays linearly to zero.
    learning_rate : initial rate in (0, 1].
    max_lloyd : limit of centre/assignment refinements.

    Returns
    -------
    centres : (N, n_features) class centres (member means); labels : (n_samples,) in 0..N-1,
    every class non-empty.
    """
    X = _features(X)
    distinct = np.unique(X, axis=0)
    N = int(check_range("n_clusters", n_clusters, 1, distinct.shape[0]))
    rng = np.random.default_rng(seed)
    lr0 = check_range("learning_rate", learning_rate, 1e-9, 1.0)
    # Initial prototypes: farthest-point spread over distinct samples (start at a random one).
    spread = [distinct[rng.integers(distinct.shape[0])]]
    d2 = ((distinct - spread[0]) ** 2).sum(axis=1)
    for _ in range(1, N):
        spread.append(distinct[int(np.argmax(d2))])
        d2 = np.minimum(d2, ((distinct - spread[-1]) ** 2).sum(axis=1))
    W = np.array(spread, dtype=float)
    total = max(1, int(epochs)) * X.shape[0]
    step = 0
    for _ in range(max(1, int(epochs))):
        for i in rng.permutation(X.shape[0]):
            lr = lr0 * (1.0 - step / total)
            w = int(np.argmin(((W - X[i]) ** 2).sum(axis=1)))
            W[w] += lr * (X[i] - W[w])
            step += 1
    labels = _nearest(X, W)
    for _ in range(max_lloyd):
        for c in range(N):  # a dead neuron takes the sample farthest from its centre
            if not np.any(labels == c):
                far = np.argmax(((X - W[labels]) ** 2).sum(axis=1))
                labels[far] = c
        W = np.array([X[labels == c].mean(axis=0) for c in range(N)])
        new = _nearest(X, W)
        counts = np.bincount(new, minlength=N)
        if np.array_equal(new, labels) or np.any(counts == 0):
            if np.all(counts > 0):
                labels = new
            break
        labels = new
    W = np.array([X[labels == c].mean(axis=0) for c in range(N)])
    return W, labels


class LVQ1:
    """LVQ network: competitive layer of prototypes + linear layer prototype -> class.

    Parameters
    ----------
    n_classes : number of classes.
    prototypes_per_class : competitive neurons per class (the paper: one, 32 for 32 classes).
    """

    def __init__(self, n_classes: int, prototypes_per_class: int = 1):
        self.n_classes = int(check_range("n_classes", n_classes, 1, 10**6))
        self.per_class = int(check_range("prototypes_per_class", prototypes_per_class, 1, 1000))
        self.prototypes: np.ndarray | None = None
        self.prototype_labels: np.ndarray | None = None

    @property
    def linear_layer(self) -> np.ndarray:
        """(n_prototypes, n_classes) 0/1 matrix: the second (linear) layer of the network."""
        _, labels = self._fitted()
        return np.eye(self.n_classes)[labels]

    def _fitted(self) -> tuple[np.ndarray, np.ndarray]:
        """``(prototypes, prototype_labels)`` of a trained network."""
        if self.prototypes is None or self.prototype_labels is None:
            raise ParameterError("LVQ1 is not trained: call fit() or set_weights() first")
        return self.prototypes, self.prototype_labels

    def set_weights(self, prototypes, prototype_labels) -> "LVQ1":
        """Load trained weights (e.g. from a cache)."""
        P = _features(prototypes)
        lab = np.asarray(prototype_labels, dtype=int).ravel()
        if lab.size != P.shape[0] or lab.min() < 0 or lab.max() >= self.n_classes:
            raise ParameterError(
                "prototype_labels must give a class in 0..n_classes-1 per prototype"
            )
        self.prototypes, self.prototype_labels = P.copy(), lab.copy()
        return self

    def fit(self, X, y, *, epochs: int = 100, learning_rate: float = 0.05, seed: int = 0) -> "LVQ1":
        """LVQ1 training; prototypes start at the class means (plus a small spread).

        The learning rate decays linearly to zero over ``epochs`` passes in random order.
        """
        X = _features(X)
        y = np.asarray(y, dtype=int).ravel()
        if y.size != X.shape[0] or y.min() < 0 or y.max() >= self.n_classes:
            raise ParameterError("y must hold one class in 0..n_classes-1 per sample")
        missing = sorted(set(range(self.n_classes)) - set(y.tolist()))
        if missing:
            raise ParameterError(f"classes {missing} have no training sample")
        rng = np.random.default_rng(seed)
        lr0 = check_range("learning_rate", learning_rate, 1e-9, 1.0)
        starts: list[np.ndarray] = []
        start_labels: list[int] = []
        for c in range(self.n_classes):
            Xc = X[y == c]
            spread = Xc.std(axis=0)
            for j in range(self.per_class):
                jitter = 0.0 if j == 0 else 0.5 * spread * rng.standard_normal(X.shape[1])
                starts.append(Xc.mean(axis=0) + jitter)
                start_labels.append(c)
        P, lab = np.array(starts), np.array(start_labels)
        total = max(1, int(epochs)) * X.shape[0]
        step = 0
        for _ in range(max(1, int(epochs))):
            for i in rng.permutation(X.shape[0]):
                lr = lr0 * (1.0 - step / total)
                w = int(np.argmin(((P - X[i]) ** 2).sum(axis=1)))
                sign = 1.0 if lab[w] == y[i] else -1.0
                P[w] += sign * lr * (X[i] - P[w])
                step += 1
        self.prototypes, self.prototype_labels = P, lab
        return self

    def predict(self, X) -> np.ndarray:
        """Class of each row of ``X`` (nearest prototype, through the linear layer)."""
        prototypes, _ = self._fitted()
        X = _features(np.atleast_2d(X))
        winners = _nearest(X, prototypes)
        return np.argmax(np.eye(prototypes.shape[0])[winners] @ self.linear_layer, axis=1)

    def score(self, X, y) -> float:
        """Fraction of rows classified as ``y``."""
        return float(np.mean(self.predict(X) == np.asarray(y, dtype=int).ravel()))
