"""Physics of the vibrogym plants: numpy/scipy only, no Gymnasium.

``linear``: the continuous-time linear model type every plant exports.
``inverted_l``: the steel inverted-L frame with two PZT actuator/sensor pairs.
"""

from vibrogym.plants.linear import DiscreteModel, LinearModel, modal_model

__all__ = ["DiscreteModel", "LinearModel", "modal_model"]
