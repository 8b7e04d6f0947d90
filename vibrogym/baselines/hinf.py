"""Mixed-sensitivity H-infinity design, and a controller that runs any discrete LTI controller.

The design of Balini et al. (2010, AMB spindle) per plane: a reduced (rigid-body) model
``G``, the neglected flexible modes as an additive uncertainty ``G_true = G + Delta W_u`` with
``||Delta||_inf <= 1``, and a first-order performance weight ``W_p`` on the sensitivity. With
``u = -K y``, ``S = (I + G K)^-1``, the controller minimises ``gamma`` in

.. math::

    \\left\\| \\begin{bmatrix} W_p S \\\\ W_u K S \\end{bmatrix} \\right\\|_\\infty < \\gamma

so ``||W_p S||_inf <= gamma`` (nominal performance) and ``||W_u K S||_inf <= gamma`` (robust
stability for additive uncertainty of size ``1/gamma`` times ``W_u``). The paper reports
``gamma`` about 3.1-3.4 and runs the controller at 2.5 kHz. Synthesis: python-control's
:func:`control.mixsyn` (two-Riccati ``hinfsyn`` with slycot's SB10AD, ``gamma`` iteration).

Weights (Skogestad & Postlethwaite, "Multivariable Feedback Control", 2nd ed., eq. 2.105):
``W_p(s) = (s / M + w_b) / (s + w_b A)`` per output, ``M`` the allowed sensitivity peak,
``w_b`` the bandwidth (rad/s), ``A`` the allowed low-frequency error.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from vibrogym.baselines.base import BaseController, CopyState, counts
from vibrogym.errors import ParameterError, ShapeError, check_choice

__all__ = [
    "first_order_weight",
    "performance_weight",
    "diagonal_weight",
    "additive_error",
    "HinfDesign",
    "mixed_sensitivity",
    "LinearController",
]


def first_order_weight(dc_gain: float, hf_gain: float, corner_rad_s: float):
    """First-order weight ``w(s) = hf (s + c dc/hf) / (s + c)``: gain ``dc`` at DC, ``hf`` far above ``c``.

    An additive-uncertainty weight covering flexible modes is small at low and large at high
    frequency (``dc < hf``). Returns a :class:`control.TransferFunction`.
    """
    import control

    for name, v in (("dc_gain", dc_gain), ("hf_gain", hf_gain), ("corner_rad_s", corner_rad_s)):
        if not np.isfinite(v) or v <= 0:
            raise ParameterError(f"{name} = {v!r} must be positive and finite")
    return control.tf([hf_gain, corner_rad_s * dc_gain], [1.0, corner_rad_s])


def performance_weight(
    max_sensitivity: float, bandwidth_rad_s: float, low_freq_error: float = 1e-3
):
    """``W_p(s) = (s / M + w_b) / (s + w_b A)`` (see the module docstring), a TransferFunction."""
    import control

    if not max_sensitivity >= 1.0:
        raise ParameterError(f"max_sensitivity = {max_sensitivity!r} must be >= 1")
    if not (np.isfinite(bandwidth_rad_s) and bandwidth_rad_s > 0):
        raise ParameterError(f"bandwidth_rad_s = {bandwidth_rad_s!r} must be positive")
    if not 0 < low_freq_error < 1:
        raise ParameterError(f"low_freq_error = {low_freq_error!r} must be in (0, 1)")
    return control.tf(
        [1.0 / max_sensitivity, bandwidth_rad_s], [1.0, bandwidth_rad_s * low_freq_error]
    )


def diagonal_weight(w, n: int):
    """The ``n x n`` diagonal :class:`control.StateSpace` ``diag(w, ..., w)``."""
    import control

    blocks = [control.ss(w)] * n
    sys = blocks[0]
    for b in blocks[1:]:
        sys = control.append(sys, b)
    return control.ss(sys)


def additive_error(G_true, G_nominal, omega) -> np.ndarray:
    """``sigma_max(G_true(jw) - G_nominal(jw))`` on the grid ``omega`` (rad/s).

    Both are :class:`control.LTI` (or :class:`~vibrogym.plants.linear.LinearModel`, which is
    converted with ``inputs="u"``). An additive weight covers the error when
    ``|W_u(jw)| >= additive_error`` on the grid.
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))

    def resp(G):
        if hasattr(G, "frequency_response") and hasattr(G, "discretize"):  # LinearModel
            return G.frequency_response(omega, inputs="u")
        return np.moveaxis(np.atleast_3d(G(1j * omega)).reshape(G.noutputs, G.ninputs, -1), -1, 0)

    E = resp(G_true) - resp(G_nominal)
    return np.linalg.svd(E, compute_uv=False)[:, 0]


@dataclass(frozen=True)
class HinfDesign:
    """A mixed-sensitivity design (see :func:`mixed_sensitivity`).

    Attributes
    ----------
    K : continuous :class:`control.StateSpace`, convention ``u = -K y``.
    gamma : achieved ``||[W_p S; W_u K S]||_inf``.
    plant, Wp, Wu : the design plant and the weights.
    """

    K: Any
    gamma: float
    plant: Any
    Wp: Any
    Wu: Any

    def feedback_controller(self):
        """The continuous controller from ``y`` to ``u`` (``-K``)."""
        return -self.K

    def discretize(
        self,
        dt: float,
        method: str = "tustin",
        prewarp_rad_s: float | None = None,
        max_pole_rad_s: float | None = None,
    ):
        """Discrete controller from ``y`` to physical ``u`` (``-K`` discretized) at ``dt`` (s).

        ``method``: ``"tustin"`` (bilinear; optional pre-warping at ``prewarp_rad_s``),
        ``"zoh"`` or ``"foh"`` (:func:`control.c2d`). The two-Riccati synthesis near the
        optimal ``gamma`` typically leaves a controller pole far above any physical frequency
        (here ~1e10 rad/s), which Tustin maps next to ``z = -1``; controller poles faster than
        ``max_pole_rad_s`` (default ``100 / dt``, well beyond the Nyquist frequency
        ``pi / dt``) are therefore first removed by residualization (DC-matching
        :func:`control.modred` in modal coordinates), which leaves the response below
        Nyquist unchanged to about ``|p_fast|^-1 w``.
        """
        import control

        check_choice("method", method, {"tustin", "zoh", "foh"})
        if not (np.isfinite(dt) and dt > 0):
            raise ParameterError(f"dt = {dt!r} s must be a positive sample time")
        K = self.feedback_controller()
        limit = 100.0 / dt if max_pole_rad_s is None else float(max_pole_rad_s)
        if K.nstates and np.any(np.abs(K.poles()) > limit):
            Km, _ = control.modal_form(K)
            fast = np.flatnonzero(np.abs(np.diag(Km.A)) > limit)
            # a real 2x2 block keeps its complex pair on the diagonal (|Re| <= |p|), so test
            # each state's block eigenvalue magnitude instead when blocks are present
            ev = np.linalg.eigvals(Km.A)
            if fast.size != np.sum(np.abs(ev) > limit):
                raise ParameterError(
                    "max_pole_rad_s: fast controller poles are complex; "
                    "choose a larger max_pole_rad_s"
                )
            K = control.modred(Km, fast, method="matchdc", warn_unstable=False)
        kw = {"prewarp_frequency": prewarp_rad_s} if (method == "tustin" and prewarp_rad_s) else {}
        return control.c2d(K, dt, method=method, **kw)


def mixed_sensitivity(plant, Wp, Wu) -> HinfDesign:
    """Mixed-sensitivity H-infinity controller for a (MIMO) plant, ``S/KS`` weighting.

    Parameters
    ----------
    plant : continuous :class:`control.StateSpace` (``p`` outputs, ``m`` inputs), or a
        :class:`~vibrogym.plants.linear.LinearModel` (its control channel is used).
        Must be stabilizable and detectable, strictly proper.
    Wp : ``p x p`` weight on ``S`` (an LTI, or a SISO LTI applied to every output).
    Wu : ``m x m`` weight on ``K S`` (an LTI, or a SISO LTI applied to every input).

    Returns
    -------
    HinfDesign
        ``K`` (``u = -K y``), ``gamma``.

    Raises
    ------
    ParameterError
        When the synthesis fails (e.g. weights infeasible, plant not stabilizable).
    """
    import control

    if hasattr(plant, "to_control") and hasattr(plant, "discretize"):
        plant = plant.to_control(inputs="u")
    plant = control.ss(plant)
    p, m = plant.noutputs, plant.ninputs
    if np.any(plant.D):
        raise ParameterError("plant: mixed_sensitivity needs a strictly proper plant (D = 0)")
    Wp = diagonal_weight(Wp, p) if control.ss(Wp).ninputs == 1 and p > 1 else control.ss(Wp)
    Wu = diagonal_weight(Wu, m) if control.ss(Wu).ninputs == 1 and m > 1 else control.ss(Wu)
    if (Wp.ninputs, Wp.noutputs) != (p, p):
        raise ShapeError(f"Wp must be {p} x {p} (or SISO), got {Wp.noutputs} x {Wp.ninputs}")
    if (Wu.ninputs, Wu.noutputs) != (m, m):
        raise ShapeError(f"Wu must be {m} x {m} (or SISO), got {Wu.noutputs} x {Wu.ninputs}")
    try:
        with warnings.catch_warnings():  # python-control's augw uses its own deprecated connect()
            warnings.simplefilter("ignore", FutureWarning)
            K, _, info = control.mixsyn(plant, Wp, Wu)
    except Exception as exc:  # slycot raises its own error classes
        raise ParameterError(f"H-infinity synthesis failed: {exc}") from exc
    return HinfDesign(K=K, gamma=float(info[0]), plant=plant, Wp=Wp, Wu=Wu)


class LinearController(CopyState, BaseController):
    """Runs a discrete :class:`control.StateSpace` controller from observation to physical command.

    ``xc[k+1] = Ac xc[k] + Bc y[k]``, ``u[k] = Cc xc[k] + Dc y[k]``, action ``clip(u / scale)``.
    The controller state is not told about the clipping (a linear controller has no
    anti-windup of its own).

    Parameters
    ----------
    controller : discrete StateSpace (``dt`` set), inputs = selected observation entries,
        outputs = physical commands.
    action_scale : scalar or (m,), physical units per unit action.
    observation_index : indices of the observation that feed the controller (default all).
    name : leaderboard identifier.
    """

    name = "linear"
    supports_batch = True
    #: What the designer reports about the design, for a baseline that made one (e.g. the
    #: AMB H-infinity's weights, gamma and robustness norms); None when given as is.
    design: dict[str, Any] | None = None

    def __init__(self, controller, *, action_scale=1.0, observation_index=None, name=None):
        import control

        sys = control.ss(controller)
        if not sys.isdtime(strict=True):
            raise ParameterError(
                "controller must be a discrete-time StateSpace (dt > 0); "
                "discretize it first, e.g. HinfDesign.discretize(dt)"
            )
        super().__init__((sys.noutputs,))
        self.Ac, self.Bc = np.asarray(sys.A), np.asarray(sys.B)
        self.Cc, self.Dc = np.asarray(sys.C), np.asarray(sys.D)
        self.dt = float(sys.dt)
        s = np.broadcast_to(np.asarray(action_scale, dtype=float), (sys.noutputs,)).copy()
        if np.any(~np.isfinite(s)) or np.any(s <= 0):
            raise ParameterError(f"action_scale = {action_scale!r} must be positive")
        self.scale = s
        self.index = None if observation_index is None else np.asarray(observation_index, dtype=int)
        if self.index is not None and self.index.size != sys.ninputs:
            raise ShapeError(
                f"observation_index selects {self.index.size} entries, "
                f"the controller has {sys.ninputs} inputs"
            )
        if name is not None:
            self.name = name
        self.reset()

    # the per-copy states of initial_state(), set by reset_states() (base.CopyState)
    _x: np.ndarray
    _saturated: np.ndarray

    def initial_state(self) -> dict[str, np.ndarray]:
        """Zero controller state and saturation count."""
        return {"_x": np.zeros(self.Ac.shape[0]), "_saturated": np.zeros(())}

    def reset(self, seed: int | None = None, mask=None) -> None:
        """Zero the controller state (of the ``mask`` copies)."""
        self.reset_states(mask)

    def act(self, observation) -> np.ndarray:
        y = np.asarray(observation, dtype=float)
        if self.index is not None:
            y = y[..., self.index]
        y = self.lead(y, self.Bc.shape[1])
        u = self._x @ self.Cc.T + y @ self.Dc.T
        self._x = self._x @ self.Ac.T + y @ self.Bc.T
        a = u / self.scale
        self._saturated = self._saturated + np.any(np.abs(a) > 1.0, axis=-1)
        return np.clip(a, -1.0, 1.0)

    def episode_info(self) -> dict[str, Any]:
        return {"saturated_steps": counts(self._saturated)}
