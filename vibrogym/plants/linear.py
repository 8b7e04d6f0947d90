"""Continuous-time linear plant models shared by every plant.

A :class:`LinearModel` holds

.. math::

    \\dot x = A x + B u + E d, \\qquad y = C x + D u + F d

with ``u`` the control inputs, ``d`` the disturbance inputs (forces, not measured) and ``y``
the outputs, all in SI units. It discretizes exactly (zero-order hold through the matrix
exponential, disturbance channel included), evaluates its frequency response, reports poles,
natural frequencies and damping, and exports to :class:`control.StateSpace`.
:func:`butterworth_lowpass` and :func:`filter_outputs` put an analog (anti-aliasing) filter
in every output path, so the filter states become part of the model and of its exact
discretization.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.signal

from vibrogym.errors import ParameterError, ShapeError, as_matrix


@dataclass(frozen=True)
class DiscreteModel:
    """Zero-order-hold discretization of a :class:`LinearModel` at sample time ``dt`` (s).

    ``x[k+1] = Ad x[k] + Bd u[k] + Ed d[k]``, ``y[k] = C x[k] + D u[k] + F d[k]``, with
    ``u`` and ``d`` held constant over each sample interval.

    Attributes
    ----------
    Ad, Bd, Ed : array
        Discrete state, input and disturbance matrices ``(n, n)``, ``(n, m)``, ``(n, q)``.
    C, D, F : array
        Output matrices ``(p, n)``, ``(p, m)``, ``(p, q)`` (as in continuous time).
    dt : float
        Sample time (s).
    """

    Ad: np.ndarray
    Bd: np.ndarray
    Ed: np.ndarray
    C: np.ndarray
    D: np.ndarray
    F: np.ndarray
    dt: float

    def to_control(self):
        """``control.StateSpace`` (discrete, ``dt``) with inputs ``[u, d]``."""
        import control

        return control.ss(
            self.Ad, np.hstack([self.Bd, self.Ed]), self.C, np.hstack([self.D, self.F]), self.dt
        )

    def process_noise_covariance(self, W) -> np.ndarray:
        """The covariance of the state increment that the disturbance samples drive.

        Parameters
        ----------
        W : (q, q) array_like
            Covariance of the held disturbance samples (e.g. ``env.design_noise()["W"]``,
            N^2 on every vibrogym env).

        Returns
        -------
        numpy.ndarray
            ``Ed W Ed'`` ((n, n), this model's state units squared), exactly symmetric.

        Notes
        -----
        The plain product is symmetric only to rounding, and python-control's Riccati
        solvers (``control.dlqe``, ``dare``) test symmetry absolutely, ``M - M' < eps``
        (machine epsilon, ``control.mateqn._is_symmetric``), which a product with entries
        above about one fails: the beam's scaled design model has entries up to 1.5e3 and
        an asymmetry of 1e-13, so ``control.dlqe(Ad, Ed, C, W, V)`` raises "QN must be a
        symmetric matrix". Pass this matrix with the identity as noise input instead:
        ``control.dlqe(Ad, np.eye(n), C, model.process_noise_covariance(W), V)`` (the
        identity products are exact, so the symmetry survives).
        """
        q = self.Ed.shape[1]
        W = as_matrix("W (disturbance covariance)", W, q, q)
        if not np.allclose(W, W.T, rtol=1e-12, atol=0):
            raise ParameterError("W (disturbance covariance) is not symmetric")
        M = self.Ed @ W @ self.Ed.T
        return (M + M.T) / 2  # floating-point addition commutes: exactly symmetric

    def sampled(self) -> "DiscreteModel":
        """The model as the vibrogym envs sample it: feedthrough one sample late.

        An env's observation after step ``k`` is the sample at the end of the hold interval,
        ``y = C x[k+1] + D u[k] + F d[k]``, and the controller's next command acts on it, so
        in the loop the feedthrough reaches the controller one sample late. Equivalent
        strictly proper model with state ``[x, u[k-1], d[k-1]]``::

            x+ = Ad x + Bd u + Ed d,   q_u+ = u,   q_d+ = d,   y = C x + D q_u + F q_d

        (``D`` and ``F`` of the result are zero). Designs for the envs should use it: on the
        beam, whose voltage-to-strain path is mostly feedthrough, a same-step design is
        unstable in the loop.
        """
        n, m, q = self.Ad.shape[0], self.Bd.shape[1], self.Ed.shape[1]
        N = n + m + q
        Ad = np.zeros((N, N))
        Ad[:n, :n] = self.Ad
        Bd = np.zeros((N, m))
        Bd[:n] = self.Bd
        Bd[n : n + m] = np.eye(m)
        Ed = np.zeros((N, q))
        Ed[:n] = self.Ed
        Ed[n + m :] = np.eye(q)
        C = np.hstack([self.C, self.D, self.F])
        p = C.shape[0]
        return DiscreteModel(Ad, Bd, Ed, C, np.zeros((p, m)), np.zeros((p, q)), self.dt)


@dataclass(frozen=True, init=False)
class LinearModel:
    """Continuous-time linear model ``(A, B, E, C, D, F)``; see the module docstring.

    Parameters
    ----------
    A : (n, n) array
    B : (n, m) array, control inputs.
    C : (p, n) array
    D : (p, m) array, optional (zeros).
    E : (n, q) array, optional, disturbance inputs (zero columns when absent).
    F : (p, q) array, optional, disturbance feedthrough (zeros).
    input_names, disturbance_names, output_names, state_names : labels (optional).
    state_scale : (n,) array, optional
        Factors of a scaled state (``x_original = state_scale * x``, see :meth:`scaled`);
        None: the original coordinates.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    #: ``D``, ``E``, ``F`` are optional arguments of the constructor (None: zeros, no
    #: disturbance input) but always arrays once built
    D: np.ndarray
    E: np.ndarray
    F: np.ndarray
    input_names: tuple[str, ...]
    disturbance_names: tuple[str, ...]
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]
    #: ``(n,)``: this model's state ``x`` is the original state divided by it
    #: (``x_original = state_scale * x``, see :meth:`scaled`); None: the original coordinates.
    state_scale: np.ndarray | None = field(compare=False)

    def __init__(
        self,
        A,
        B,
        C,
        D=None,
        E=None,
        F=None,
        input_names: Iterable[str] = (),
        disturbance_names: Iterable[str] = (),
        output_names: Iterable[str] = (),
        state_names: Iterable[str] = (),
        state_scale: np.ndarray | None = None,
    ):
        A = as_matrix("A", A, None, None)
        n = A.shape[0]
        if A.shape[1] != n:
            raise ShapeError(f"A must be square, got shape {A.shape}")
        B = as_matrix("B", B, n, None) if np.size(B) else np.zeros((n, 0))
        C = as_matrix("C", C, None, n)
        p, m = C.shape[0], B.shape[1]
        D = np.zeros((p, m)) if D is None else as_matrix("D", D, p, m)
        E = np.zeros((n, 0)) if E is None or np.size(E) == 0 else as_matrix("E", E, n, None)
        q = E.shape[1]
        F = np.zeros((p, q)) if F is None else as_matrix("F", F, p, q)
        for name, value in (("A", A), ("B", B), ("C", C), ("D", D), ("E", E), ("F", F)):
            object.__setattr__(self, name, value)
        for name, given, size in (
            ("input_names", input_names, m),
            ("disturbance_names", disturbance_names, q),
            ("output_names", output_names, p),
            ("state_names", state_names, n),
        ):
            labels = tuple(given)
            if labels and len(labels) != size:
                raise ShapeError(f"{name} has {len(labels)} labels, expected {size}")
            object.__setattr__(self, name, labels)
        object.__setattr__(self, "state_scale", state_scale)

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_disturbances(self) -> int:
        return self.E.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    # -- analysis ------------------------------------------------------------------------
    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (rad/s), sorted by magnitude."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(np.abs(ev), kind="stable")]

    def natural_frequencies(self) -> tuple[np.ndarray, np.ndarray]:
        """Natural frequencies ``|p|`` (rad/s) and damping ratios ``-Re(p)/|p|`` of the poles.

        Complex-conjugate pairs are reported once (the member with positive imaginary part);
        real poles appear individually. Sorted by frequency.
        """
        p = self.poles()
        keep = p[(p.imag > 0) | (np.abs(p.imag) <= 1e-12 * np.maximum(1.0, np.abs(p)))]
        wn = np.abs(keep)
        zeta = np.where(wn > 0, -keep.real / np.where(wn > 0, wn, 1.0), -1.0)
        order = np.argsort(wn, kind="stable")
        return wn[order], zeta[order]

    def frequency_response(self, omega, inputs: str = "u") -> np.ndarray:
        """Complex frequency response at angular frequencies ``omega`` (rad/s).

        Parameters
        ----------
        omega : array_like, shape (k,)
        inputs : ``"u"`` (control), ``"d"`` (disturbance) or ``"all"`` (``[u, d]``).

        Returns
        -------
        H : ndarray, shape (k, p, m_selected); ``H[i] = C (j w_i I - A)^-1 B + D``.
        """
        Bsel, Dsel = self._select_inputs(inputs)
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        # Diagonalise once when A is diagonalisable and well conditioned, else solve per freq.
        ev, V = np.linalg.eig(self.A)
        if np.linalg.cond(V) < 1e8:
            CV = self.C @ V
            VinvB = np.linalg.solve(V, Bsel)
            resolvent = 1.0 / (1j * omega[:, None] - ev[None, :])  # (k, n)
            H = np.einsum("pn,kn,nm->kpm", CV, resolvent, VinvB)
        else:
            eye = np.eye(self.n_states)
            H = np.stack([self.C @ np.linalg.solve(1j * w * eye - self.A, Bsel) for w in omega])
        return H + Dsel[None, :, :]

    def _select_inputs(self, inputs: str):
        if inputs == "u":
            return self.B, self.D
        if inputs == "d":
            return self.E, self.F
        if inputs == "all":
            return np.hstack([self.B, self.E]), np.hstack([self.D, self.F])
        raise ParameterError(f"inputs = {inputs!r} is not one of ['all', 'd', 'u']")

    # -- conversion ----------------------------------------------------------------------
    def discretize(self, dt: float) -> DiscreteModel:
        """Exact zero-order-hold discretization at sample time ``dt`` (s).

        Uses the block matrix exponential ``expm([[A, [B E]], [0, 0]] dt)``, so the
        disturbance channel is held over the sample interval like the control input.
        """
        if not np.isfinite(dt) or dt <= 0:
            raise ParameterError(f"dt = {dt!r} s must be a positive finite sample time")
        n, m, q = self.n_states, self.n_inputs, self.n_disturbances
        big = np.zeros((n + m + q, n + m + q))
        big[:n, :n] = self.A
        big[:n, n : n + m] = self.B
        big[:n, n + m :] = self.E
        phi = scipy.linalg.expm(big * dt)
        return DiscreteModel(
            Ad=phi[:n, :n],
            Bd=phi[:n, n : n + m],
            Ed=phi[:n, n + m :],
            C=self.C.copy(),
            D=self.D.copy(),
            F=self.F.copy(),
            dt=float(dt),
        )

    def to_control(self, inputs: str = "all"):
        """Export to :class:`control.StateSpace` (continuous time).

        ``inputs="all"`` (default) gives inputs ``[u, d]``; ``"u"`` or ``"d"`` select one
        channel group.
        """
        import control

        Bsel, Dsel = self._select_inputs(inputs)
        names = {
            "u": self.input_names,
            "d": self.disturbance_names,
            "all": self.input_names + self.disturbance_names,
        }[inputs]
        kwargs = {}
        if names and len(names) == Bsel.shape[1]:
            kwargs["inputs"] = list(names)
        if self.output_names:
            kwargs["outputs"] = list(self.output_names)
        return control.ss(self.A, Bsel, self.C, Dsel, **kwargs)

    def with_state_scale(self, scale) -> "LinearModel":
        """The same model in the states ``x / scale`` (a diagonal similarity transform:
        ``A' = S^-1 A S``, ``B' = S^-1 B``, ``E' = S^-1 E``, ``C' = C S`` with ``S =
        diag(scale)``; same poles, same input-output behaviour)."""
        d = np.asarray(scale, dtype=float).reshape(-1)
        if d.shape != (self.n_states,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ParameterError(
                f"state scale must be {self.n_states} positive finite numbers, got {scale!r}"
            )
        total = d if self.state_scale is None else self.state_scale * d
        return LinearModel(
            self.A * d[None, :] / d[:, None],
            self.B / d[:, None],
            self.C * d[None, :],
            self.D,
            self.E / d[:, None],
            self.F,
            self.input_names,
            self.disturbance_names,
            self.output_names,
            self.state_names,
            total,
        )

    def scaled(self, output_weight=None) -> "LinearModel":
        """The model in well-scaled states, for designs with off-the-shelf solvers.

        Physical or modal coordinates can be badly scaled (the inverted-L's modal model has
        ``|C| ~ 6e5`` V per modal unit and ``|B| ~ 2e-3``): python-control's
        ``dlqr(Ad, Bd, C.T @ Q @ C, R)`` then fails (SLICOT's "poor scaling", or its
        absolute symmetry test of ``C.T @ Q @ C``). Two diagonal steps fix it:

        1. SLICOT ``TB01ID`` (through slycot, as MATLAB's ``ssbal``) balances the system
           matrix ``[[A, [B E]], [W C, 0]]`` by powers of 10 (``W = diag(output_weight)``);
        2. one power of 2 for every state makes ``max |W C| `` lie in (0.7, 1.4], so
           ``C.T @ W**2 @ C`` has entries of order one.

        Parameters
        ----------
        output_weight : (p,) array, optional
            Weights of the outputs (e.g. the square roots of the diagonal of the reward's
            ``Q``; zero for outputs the cost does not see); default ones.

        Returns
        -------
        LinearModel
            The same model (poles, frequency response, ``D``, ``F``) in the states
            ``x / state_scale``; :attr:`state_scale` records the factors.
        """
        import slycot

        w = np.ones(self.n_outputs) if output_weight is None else np.asarray(output_weight, float)
        if w.shape != (self.n_outputs,) or np.any(w < 0) or not np.any(w > 0):
            raise ParameterError(
                f"output_weight must be {self.n_outputs} non-negative numbers, "
                f"not all zero, got {output_weight!r}"
            )
        n, BE = self.n_states, np.hstack([self.B, self.E])
        *_, scale = slycot.tb01id(
            n,
            BE.shape[1],
            self.n_outputs,
            0.0,
            self.A.copy(),
            BE.copy(),
            w[:, None] * self.C,
            job="A",
        )
        step = self.with_state_scale(scale)
        peak = np.abs(w[:, None] * step.C).max()
        return (
            step
            if peak == 0
            else step.with_state_scale(np.full(n, 2.0 ** -np.round(np.log2(peak))))
        )

    def output_subset(self, rows) -> "LinearModel":
        """The same model with only the outputs ``rows`` (indices)."""
        rows = list(rows)
        names = tuple(self.output_names[i] for i in rows) if self.output_names else ()
        return LinearModel(
            self.A,
            self.B,
            self.C[rows],
            self.D[rows],
            self.E,
            self.F[rows],
            self.input_names,
            self.disturbance_names,
            names,
            self.state_names,
            self.state_scale,
        )


def modal_model(
    omega, zeta, input_shapes, output_shapes, disturbance_shapes=None, output_velocity_shapes=None
) -> LinearModel:
    """State-space model of decoupled second-order modes.

    For modal coordinates ``eta_k`` with ``eta_k'' + 2 zeta_k w_k eta_k' + w_k^2 eta_k =
    b_k u + e_k d`` the state is ordered ``[eta_1, eta_1', eta_2, eta_2', ...]`` (as in
    Kumar et al., eq. 4) and ``y = sum_k c_k eta_k (+ v_k eta_k')``.

    Parameters
    ----------
    omega : (r,) natural frequencies (rad/s).
    zeta : (r,) or scalar damping ratios.
    input_shapes : (r, m) modal input coefficients ``b_k``.
    output_shapes : (p, r) modal displacement output coefficients ``c_k``.
    disturbance_shapes : (r, q) modal disturbance coefficients ``e_k`` (optional).
    output_velocity_shapes : (p, r) modal velocity output coefficients (optional).

    Returns
    -------
    LinearModel
        ``2 r`` states, the inputs, disturbances and outputs of the shapes given.
    """
    omega = np.asarray(omega, dtype=float)
    r = omega.size
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), (r,))
    Bm = np.atleast_2d(np.asarray(input_shapes, dtype=float)).reshape(r, -1)
    Cm = np.atleast_2d(np.asarray(output_shapes, dtype=float)).reshape(-1, r)
    A = np.zeros((2 * r, 2 * r))
    A[0::2, 1::2] = np.eye(r)
    A[1::2, 0::2] = -np.diag(omega**2)
    A[1::2, 1::2] = -np.diag(2 * zeta * omega)
    B = np.zeros((2 * r, Bm.shape[1]))
    B[1::2] = Bm
    C = np.zeros((Cm.shape[0], 2 * r))
    C[:, 0::2] = Cm
    if output_velocity_shapes is not None:
        C[:, 1::2] = np.asarray(output_velocity_shapes, dtype=float).reshape(-1, r)
    E = None
    if disturbance_shapes is not None:
        Em = np.atleast_2d(np.asarray(disturbance_shapes, dtype=float)).reshape(r, -1)
        E = np.zeros((2 * r, Em.shape[1]))
        E[1::2] = Em
    return LinearModel(A, B, C, E=E)


def butterworth_lowpass(order: int, cutoff_hz: float) -> LinearModel:
    """Analog Butterworth low-pass filter (SISO, unit static gain) as a :class:`LinearModel`.

    Designed with :func:`scipy.signal.butter` (``analog=True``, cut-off ``cutoff_hz`` Hz at
    -3 dB), realized with :func:`scipy.signal.zpk2ss` and diagonally balanced
    (:func:`scipy.linalg.matrix_balance`), so its states are of the order of its input. It is
    strictly proper (``D = 0``).

    Parameters
    ----------
    order : 1 <= order <= 8.
    cutoff_hz : cut-off frequency (Hz), positive.
    """
    from vibrogym.errors import check_range

    n = int(check_range("order", order, 1, 8))
    if n != order:
        raise ParameterError(f"order = {order!r} must be an integer in [1, 8]")
    fc = check_range("cutoff_hz", cutoff_hz, np.finfo(float).tiny, np.inf, "Hz")
    z, p, k = scipy.signal.butter(n, 2 * np.pi * fc, btype="low", analog=True, output="zpk")
    A, B, C, _ = scipy.signal.zpk2ss(z, p, k)
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A = A * (1.0 / scale)[:, None] * scale[None, :]
    B, C = B / scale[:, None], C * scale[None, :]
    g = B.max()  # input scale: states of the order of the (static) input
    return LinearModel(A, B / g, C * g, D=np.zeros((1, 1)))


def filter_outputs(model: LinearModel, filt: LinearModel) -> LinearModel:
    """``model`` with the strictly proper SISO filter ``filt`` in series with every output.

    The state becomes ``[x, xf_1, ..., xf_p]`` (the plant's state first, then the filter
    states of output 1, 2, ...)::

        x'    = A x + B u + E d
        xf_i' = Af xf_i + bf (C_i x + D_i u + F_i d)
        y_i   = cf xf_i

    so the plant's feedthrough enters the filter and the result has ``D = F = 0``.
    """
    if filt.n_inputs != 1 or filt.n_outputs != 1:
        raise ShapeError(f"filt must be SISO, got {filt.n_outputs} x {filt.n_inputs}")
    if np.any(filt.D):
        raise ParameterError("filt must be strictly proper (D = 0)")
    n, p, nf = model.n_states, model.n_outputs, filt.n_states
    eye = np.eye(p)
    Bf, Cf = np.kron(eye, filt.B), np.kron(eye, filt.C)
    A = np.block([[model.A, np.zeros((n, p * nf))], [Bf @ model.C, np.kron(eye, filt.A)]])
    B = np.vstack([model.B, Bf @ model.D])
    E = np.vstack([model.E, Bf @ model.F])
    C = np.hstack([np.zeros((p, n)), Cf])
    names = model.state_names
    if names:
        names = names + tuple(f"filter_{o}_{k}" for o in range(p) for k in range(nf))
    return LinearModel(
        A,
        B,
        C,
        E=E,
        input_names=model.input_names,
        disturbance_names=model.disturbance_names,
        output_names=model.output_names,
        state_names=names,
    )
