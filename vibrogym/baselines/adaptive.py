"""Registration of the adaptive baselines of the inverted-L paper (Kumar et al.).

* ``lvq_switching``: offline classes of the 160-system grid, LVQ classification of the
  first two natural frequencies estimated from the PSD every ``window`` samples, switching
  of model, LQR and Kalman gains (:mod:`vibrogym.baselines.lvq_switching`).
* ``alqg``: explicit adaptive LQG, RLS on a multivariable ARX model with the dead zone of
  eq. 24 and periodic LQG redesign (:mod:`vibrogym.baselines.alqg`).
"""

from __future__ import annotations

from vibrogym.baselines.alqg import ALQGController
from vibrogym.baselines.lvq_switching import LVQSwitchingController
from vibrogym.baselines.registry import register
from vibrogym.envs import catalog

INVERTED_L = catalog.env_ids("kumar")


@register(
    "lvq_switching",
    "LVQ classification switching of LQG gains (Kumar et al. sec. 4), "
    "re-identification every 512 samples",
    env_ids=INVERTED_L,
    forwards=(LVQSwitchingController.from_env, LVQSwitchingController.__init__),
    fixed=("initial_class",),
)
def _lvq(env, *, window: int = 512, **options):
    return LVQSwitchingController.from_env(env, window=window, **options)


@register(
    "lvq_switching_256",
    "LVQ classification switching, re-identification every 256 samples",
    env_ids=INVERTED_L,
    forwards=(LVQSwitchingController.from_env, LVQSwitchingController.__init__),
    fixed=("initial_class", "window"),
)
def _lvq_256(env, **options):
    return LVQSwitchingController.from_env(env, window=256, **options)


@register(
    "alqg",
    "explicit adaptive LQG: RLS on a multivariable ARX model, dead zone, "
    "periodic LQG redesign (Kumar et al. sec. 3.3)",
    env_ids=INVERTED_L,
    forwards=(ALQGController.from_env, ALQGController.__init__),
)
def _alqg(env, **options):
    return ALQGController.from_env(env, **options)
