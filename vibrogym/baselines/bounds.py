"""Upper bounds for the leaderboard: controllers that know what no real controller knows.

They are registered with ``kind="bound"`` (:mod:`vibrogym.baselines.registry`): rows of their
own kind that show where headroom exists, not competitors. They read the simulation's truth
only through the env's named, privileged oracle interface
(:class:`vibrogym.envs.adapters.OracleAccess`), never through its core.

``bound_clairvoyant_lqg``
    Output feedback (the noisy sensors) designed on the *simulation's own* model (all
    ``sim_modes`` modes with the static correction on the inverted-L, the 20-state model on
    the beam, as the env samples it) at the *true* parameters of every instant: at a payload
    change it switches to the design for the new payload at once and maps its estimate with
    the simulation's own state map. Measurement noise: the episode's true sensor noise.
    Process noise: the episode's true random tip force (its first-order low-pass filter
    modelled exactly) when it has one; impulses are not a stationary noise, so without a
    random force the tip force is modelled as white with the design's
    ``disturbance_std`` (what the nominal ``lqg`` assumes).
``bound_lqr``
    Full-state LQR on the true simulation state (read each step, exact, noise-free) with
    the gain of the true model at the true parameters: no estimation error at all.

Both use the reward's weights (``cost_weights``) on the output the reward weighs
(``oracle_performance_model``: the beam's tip deflection by default), so they optimise the
scored cost. They are
bounds in the LQG sense (optimal for the linear Gaussian problem they solve), not proofs
that no controller does better on an impulse: ``tests/test_bounds.py`` checks that each ties
or beats the nominal ``lqg`` on its scenarios.
"""

from __future__ import annotations

import numpy as np

from vibrogym.baselines.base import BaseController
from vibrogym.baselines.lqg import LQGController, discrete_lqr, output_weights
from vibrogym.baselines.registry import register
from vibrogym.baselines.structural import STRUCTURES
from vibrogym.errors import ParameterError


def _params_key(params: dict) -> tuple:
    return tuple(sorted((k, round(float(v), 12)) for k, v in params.items()))


def clairvoyant_lqg(env, params: dict | None = None) -> LQGController:
    """The LQG of ``bound_clairvoyant_lqg`` for ``env``'s true model at ``params`` (default:
    the true parameters now) and the episode's true noise (see the module docstring)."""
    params = env.oracle_params() if params is None else params
    noise = env.oracle_noise()
    s = env.oracle_model(**params).sampled()
    z = env.oracle_performance_model(**params).sampled()  # the output the reward weighs
    Q, R = env.cost_weights()
    G = s.Ed.copy()
    Ad = s.Ad.copy()
    if noise["force_std"] > 0:  # f_k = a f_{k-1} + sqrt(1 - a^2) std w_k, f_{k-1} = d_prev
        a = noise["force_pole"]
        Ad[:, -1] += a * G[:, 0]
        G *= np.sqrt(1.0 - a * a) * noise["force_std"]
        W = np.eye(1)
    else:
        W = np.diag(np.atleast_1d(env.design_noise()["disturbance_std"]) ** 2)
    V = np.diag(np.maximum(noise["sensor_std"], 1e-9) ** 2)
    return LQGController(
        Ad,
        s.Bd,
        s.C,
        s.D,
        Q,
        R,
        W,
        V,
        G=G,
        action_scale=env.action_scale,
        dt=s.dt,
        name="bound_clairvoyant_lqg",
        Cz=z.C,
        Dz=z.D,
    )


class ClairvoyantLQG(BaseController):
    """LQG redesigned on the true model at every parameter change (module docstring).

    Parameters
    ----------
    env : the env it plays (single env; read through its oracle interface).
    """

    name = "bound_clairvoyant_lqg"

    def __init__(self, env):
        super().__init__(env.action_space.shape)
        self.env = env
        self._designs: dict[tuple, LQGController] = {}
        # the episode (reset()): the parameters designed for, the LQG playing them (None
        # until the first act) and the number of redesigns
        self._params: dict | None
        self.active: LQGController | None
        self.switches: int
        self.reset()

    def _design(self, params: dict) -> LQGController:
        key = _params_key(params)
        if key not in self._designs:
            self._designs[key] = clairvoyant_lqg(self.env, params)
        return self._designs[key]

    def reset(self, seed: int | None = None) -> None:
        """Forget the designs (the next episode may have other noise) and the estimate."""
        self._designs.clear()
        self._params = None
        self.active = None
        self.switches = 0

    def act(self, observation):
        params = self.env.oracle_params()
        if self.active is None:
            self._params, self.active = params, self._design(params)
            self.active.reset()
        elif params != self._params:
            new = self._design(params)
            xbar = self.active._xbar.copy()
            nx = self.env.oracle_state().size  # modal states; the rest: held input/force
            xbar[:nx] = self.env.oracle_state_map(self._params, params) @ xbar[:nx]
            new.reset()
            new._xbar[: xbar.size] = xbar
            self._params, self.active = params, new
            self.switches += 1
        return self.active.act(observation)

    def episode_info(self):
        return {**self.active.episode_info(), "switches": self.switches} if self.active else {}


class FullStateLQR(BaseController):
    """``u = -K x`` on the true state with the LQR gain of the true model (module docstring).

    ``K`` minimises the reward's ``sum y+'Q y+ + u'Ru`` with ``y+ = C Ad x + (C Bd + D) u``,
    the noise-free output after the step, for the simulation's discrete model (:func:`~vibrogym.baselines.lqg.discrete_lqr` with the cross term of
    :func:`~vibrogym.baselines.lqg.output_weights`); redesigned at every parameter change.
    """

    name = "bound_lqr"

    def __init__(self, env):
        super().__init__(env.action_space.shape)
        self.env = env
        self._gains: dict[tuple, np.ndarray] = {}

    def gain(self, params: dict) -> np.ndarray:
        """``K`` (physical command per state) at ``params``."""
        key = _params_key(params)
        if key not in self._gains:
            d = self.env.oracle_performance_model(**params)  # the output the reward weighs
            Q, R = self.env.cost_weights()
            # the reward's output is the one after the step: y+ = C Ad x + (C Bd + D) u
            Qx, Ru, N = output_weights(d.C @ d.Ad, d.C @ d.Bd + d.D, Q, R)
            self._gains[key] = discrete_lqr(d.Ad, d.Bd, Qx, Ru, N)[0]
        return self._gains[key]

    def act(self, observation):
        K = self.gain(self.env.oracle_params())
        u = -K @ self.env.oracle_state()
        return np.clip(u / self.env.action_scale, -1.0, 1.0)


def _oracle_env(env):
    try:
        env.oracle_model()
    except AttributeError:
        raise ParameterError(f"{type(env).__name__} has no oracle model for a bound") from None
    return env


@register(
    "bound_clairvoyant_lqg",
    "BOUND: LQG on the simulation's own model at the true "
    "parameters of every instant, true noise (privileged)",
    env_ids=STRUCTURES,
    kind="bound",
)
def _bound_clairvoyant_lqg(env):
    return ClairvoyantLQG(_oracle_env(env))


@register(
    "bound_lqr",
    "BOUND: full-state LQR on the true simulation state and model (privileged)",
    env_ids=STRUCTURES,
    kind="bound",
)
def _bound_lqr(env):
    return FullStateLQR(_oracle_env(env))
