"""Two-dimensional Euler-Bernoulli frame elements (3 DOF per node: u_x, u_y, theta_z).

Each element couples axial stretching (linear shape functions) and in-plane bending
(cubic Hermite shape functions); the mass matrix is the consistent one. Standard textbook
matrices (e.g. Przemieniecki, *Theory of Matrix Structural Analysis*, 1968, ch. 5 and 11;
Cook et al., *Concepts and Applications of FEA*, 4th ed., sec. 2.4 and 11.3).
"""

from __future__ import annotations

import numpy as np

from vibrogym.errors import ParameterError


def element_matrices(length: float, EA: float, EI: float, rhoA: float, angle: float):
    """Global-frame stiffness and consistent mass (6x6) of one frame element.

    Parameters
    ----------
    length : element length (m).
    EA : axial stiffness (N). EI : bending stiffness (N m^2). rhoA : mass per length (kg/m).
    angle : element direction from the global x axis (rad).

    DOF order: ``[u1, v1, th1, u2, v2, th2]`` in global coordinates.
    """
    L = length
    k = np.zeros((6, 6))
    a = EA / L
    k[np.ix_([0, 3], [0, 3])] = a * np.array([[1, -1], [-1, 1]])
    b = EI / L**3
    kb = b * np.array(
        [
            [12, 6 * L, -12, 6 * L],
            [6 * L, 4 * L**2, -6 * L, 2 * L**2],
            [-12, -6 * L, 12, -6 * L],
            [6 * L, 2 * L**2, -6 * L, 4 * L**2],
        ]
    )
    bend = [1, 2, 4, 5]
    k[np.ix_(bend, bend)] = kb
    m = np.zeros((6, 6))
    m[np.ix_([0, 3], [0, 3])] = rhoA * L / 6 * np.array([[2, 1], [1, 2]])
    mb = (
        rhoA
        * L
        / 420
        * np.array(
            [
                [156, 22 * L, 54, -13 * L],
                [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                [54, 13 * L, 156, -22 * L],
                [-13 * L, -3 * L**2, -22 * L, 4 * L**2],
            ]
        )
    )
    m[np.ix_(bend, bend)] = mb
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    T = np.zeros((6, 6))
    T[:3, :3] = r
    T[3:, 3:] = r
    return T.T @ k @ T, T.T @ m @ T


def assemble(nodes: np.ndarray, elements, sections):
    """Assemble global stiffness and mass matrices.

    Parameters
    ----------
    nodes : (N, 2) node coordinates (m).
    elements : sequence of (i, j) node index pairs.
    sections : sequence of (EA, EI, rhoA) per element.

    Returns
    -------
    K, M : (3N, 3N) arrays; node ``i`` owns DOFs ``3i, 3i+1, 3i+2`` (u_x, u_y, theta).
    """
    ndof = 3 * len(nodes)
    K = np.zeros((ndof, ndof))
    M = np.zeros((ndof, ndof))
    for (i, j), (EA, EI, rhoA) in zip(elements, sections):
        d = nodes[j] - nodes[i]
        ke, me = element_matrices(float(np.hypot(*d)), EA, EI, rhoA, float(np.arctan2(d[1], d[0])))
        idx = np.r_[3 * i : 3 * i + 3, 3 * j : 3 * j + 3]
        K[np.ix_(idx, idx)] += ke
        M[np.ix_(idx, idx)] += me
    return K, M


def segment_mesh(breakpoints, n_elements: int) -> np.ndarray:
    """Coordinates along a limb with nodes at every breakpoint and ``n_elements`` in total.

    Elements are shared among the segments between breakpoints in proportion to their
    length, at least one per segment, so patch edges always coincide with nodes.
    """
    bp = np.unique(np.asarray(breakpoints, dtype=float))  # coinciding breakpoints merge
    lengths = np.diff(bp)
    if n_elements < lengths.size:
        raise ParameterError(
            f"n_elements = {n_elements} is too small: the limb has {lengths.size} segments"
        )
    counts = np.ones(lengths.size, dtype=int)
    for _ in range(n_elements - lengths.size):  # largest remaining element length gets one more
        counts[np.argmax(lengths / counts)] += 1
    pieces = [np.linspace(a, b, c + 1)[:-1] for a, b, c in zip(bp[:-1], bp[1:], counts)]
    return np.concatenate(pieces + [bp[-1:]])
