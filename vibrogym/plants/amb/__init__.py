"""The AMB spindle: a rotor on two radial magnetic bearings (MBC500-like; digest section 3).

``params``: :class:`AMBParams` (sources and reasons); ``magnet``: the exact pair force and its
derivatives; ``rotor``: rigid + gyroscopic + first bending mode + amplifiers, linearisation;
``simulate``: the batched nonlinear simulator; ``decentralized``: the rig-like PD stabiliser.
"""

from vibrogym.plants.amb.decentralized import DecentralizedPD
from vibrogym.plants.amb.magnet import force_derivatives, linear_coefficients, pair_force
from vibrogym.plants.amb.params import AXES, AMBParams
from vibrogym.plants.amb.rotor import (
    equilibrium,
    linear_model,
    linearized_model,
    plane_linear_model,
    plane_model,
    whirl_frequencies,
)
from vibrogym.plants.amb.simulate import AMBSimulator

__all__ = [
    "AXES",
    "AMBParams",
    "AMBSimulator",
    "DecentralizedPD",
    "equilibrium",
    "force_derivatives",
    "linear_coefficients",
    "linear_model",
    "linearized_model",
    "pair_force",
    "plane_linear_model",
    "plane_model",
    "whirl_frequencies",
]
