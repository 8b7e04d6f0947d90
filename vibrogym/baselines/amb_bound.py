"""``bound_amb_clairvoyant``: an upper bound for the AMB spindle that knows the disturbances.

Registered with ``kind="bound"`` (:mod:`vibrogym.baselines.registry`): a row that shows the
headroom on the AMB task, not a competitor. It reads the simulation's truth only through
the env's PRIVILEGED oracle interface (:class:`vibrogym.envs.adapters.OracleAccess`):
``oracle_params`` (the true speed) and ``oracle_disturbances`` (the true unbalance
magnitude, its angle at every step and the axial position it acts at; the external bearing
force held now).

What it does
------------
Feedback: the nominal ``lqg_amb`` design (:func:`vibrogym.baselines.amb_lqg.design_lqg`,
the LQG on the env's linearisation, which is the simulator's own linearisation, at the
*true* speed), ``u_K = K(z) y``. Feed-forward: for a disturbance ``w`` that is a sinusoid of
the rotation frequency (the unbalance) or a constant (the external force), the cheapest
periodic steady state of the linearised plant under the reward's cost is the weighted least
squares

.. math::

    U^* = -(G^H Q G + R)^{-1} G^H Q H W,\\qquad Y^* = G U^* + H W,

with ``G = G(e^{j Omega dt})`` the sampled (zero-order hold) plant from the currents,
``H = C (j Omega I - A)^{-1} E_w`` the *continuous* response to the force, which sampled at
the control instants is exact for a continuous sinusoid (and ``-C A^{-1} E_w`` at DC).
Adding ``u_ff = U^* - K(e^{j Omega dt}) Y^*`` to the loop makes ``(Y^*, U^*)`` its steady
state whatever the (stabilising) ``K``: ``(I - G K) Y = G u_ff + H W = (I - G K) Y^*``.
Commands are the total currents (the rig's internal PD is cancelled as in every AMB
baseline, :class:`~vibrogym.baselines.amb.CancelInternal`).

In what sense it is a bound
---------------------------
It is optimal, for the *linearised* plant, against the part of the cost a controller can
act on with exact disturbance knowledge: the periodic (unbalance) and constant
(external force) responses are the cost-minimising steady states, cancelled from the first
step (no adaptation transient, no integral-action transient), and the random part is left
to the LQG at the true speed. It is not a proof that no controller does better on the
nonlinear plant (the magnet law is linearised, the feed-forward of a force step arrives one
step late, and the LQG is the design-noise one); ``tests/test_amb_bounds.py`` checks that it
beats or ties every classical AMB baseline on the AMB task's test scenarios.
"""

from __future__ import annotations

import numpy as np

from vibrogym.baselines.amb import AMB, _lqg_design, _sampled, _wrap
from vibrogym.baselines.base import BaseController
from vibrogym.baselines.hinf import LinearController
from vibrogym.baselines.registry import register
from vibrogym.baselines.unbalance import frequency_response
from vibrogym.errors import ParameterError

__all__ = ["ClairvoyantAMB", "steady_state_feedforward"]

#: A design at one speed: the running LQG, F_unbalance (4, 2), F_force (4, 4).
_Design = tuple[LinearController, np.ndarray, np.ndarray]


def steady_state_feedforward(G: np.ndarray, H: np.ndarray, K: np.ndarray, Q, R) -> np.ndarray:
    """``F`` with ``u_ff = F W``: the feed-forward (complex amplitude per unit disturbance
    amplitude ``W``) that makes the loop's steady state the cheapest one (module docstring).

    Parameters
    ----------
    G : (4, 4) complex, plant frequency response currents (A) -> gaps (m) at the frequency.
    H : (4, k) complex, response disturbance -> gaps at the same frequency.
    K : (4, 4) complex, controller frequency response gaps -> currents (``u = K y``).
    Q, R : reward weights on the gaps and the currents.
    """
    GH = G.conj().T
    U = -np.linalg.solve(GH @ Q @ G + R, GH @ Q @ H)
    Y = G @ U + H
    return U - K @ Y


class ClairvoyantAMB(BaseController):
    """LQG at the true speed plus exact feed-forward of the true disturbances (module docstring).

    Parameters
    ----------
    env : the unwrapped AMB env (read through its design and oracle interfaces).
    """

    name = "bound_amb_clairvoyant"

    def __init__(self, env):
        super().__init__((4,))
        if not callable(getattr(env, "oracle_disturbances", None)):
            raise ParameterError(
                f"{type(env).__name__} has no oracle_disturbances() for the AMB bound"
            )
        self.env = env
        self._lqg = _lqg_design(env, 1.0)
        self._designs: dict[float, _Design] = {}
        self._active: _Design | None  # the episode's design (reset(): None until the first act)
        self.reset()

    def design(self, speed_rpm: float) -> _Design:
        """``(controller, F_unbalance (4, 2), F_force (4, 4))`` at ``speed_rpm`` (cached):
        the LQG and the feed-forward maps of a unit unbalance force (x, y) at the rotation
        frequency and of a unit constant bearing force."""
        key = float(speed_rpm)
        if key not in self._designs:
            env = self.env
            dt = float(env.dt)
            model = env.design_model(speed_rpm=key, coordinates="model")  # E_u's states
            plant = _sampled(model, dt)
            K = self._lqg(key)
            Q, R = env.cost_weights()
            omega = float(env.oracle_disturbances()["speed_rad_s"])
            Eu = env.oracle_disturbances()["unbalance_input"]
            A, C = np.asarray(model.A), np.asarray(model.C)
            n = A.shape[0]
            z = np.exp(1j * omega * dt)
            Hu = C @ np.linalg.solve(1j * omega * np.eye(n) - A, Eu)
            Fu = steady_state_feedforward(
                frequency_response(plant, z), Hu, frequency_response(K, z), Q, R
            )
            Hf = -C @ np.linalg.solve(A, np.asarray(model.E))
            Ff = steady_state_feedforward(
                frequency_response(plant, 1.0), Hf, frequency_response(K, 1.0), Q, R
            ).real
            self._designs[key] = (
                LinearController(K, action_scale=env.action_scale, name=self.name),
                Fu,
                Ff,
            )
        return self._designs[key]

    def reset(self, seed: int | None = None) -> None:
        self._active = None

    def act(self, observation):
        env = self.env
        if self._active is None:
            self._active = self.design(env.oracle_params()["speed_rpm"])
            self._active[0].reset()
        lin, Fu, Ff = self._active
        d = env.oracle_disturbances()
        amp = d["unbalance_kg_m"] * d["speed_rad_s"] ** 2
        # force [cos th, sin th] amp = Re(amp [1, -j] e^{j th})
        W = amp * np.array([1.0, -1j]) * np.exp(1j * d["unbalance_angle"])
        u_ff = (Fu @ W).real + Ff @ d["external_force"]
        a = lin.act(observation) + u_ff / lin.scale
        return np.clip(a, -1.0, 1.0)

    def episode_info(self):
        return self._active[0].episode_info() if self._active else {}


@register(
    "bound_amb_clairvoyant",
    "BOUND: LQG at the true speed plus exact feed-forward of "
    "the true unbalance and external force (privileged)",
    env_ids=AMB,
    kind="bound",
)
def _bound_amb_clairvoyant(env, *, cancel_internal: bool = True):
    return _wrap(env, ClairvoyantAMB(env), cancel_internal)
