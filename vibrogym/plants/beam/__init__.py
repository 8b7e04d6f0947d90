"""Viscoelastic piezo-laminated cantilever beam (Norlander 2014 thesis, ch. 5.3).

* :mod:`~vibrogym.plants.beam.params`: geometry and GSLS material (:class:`BeamParams`).
* :mod:`~vibrogym.plants.beam.reference`: exact frequency response (the "true system").
* :mod:`~vibrogym.plants.beam.fem`: converged GSLS finite-element time-domain model.
* :mod:`~vibrogym.plants.beam.reduced`: order-6 design models (Method 1, Method 2, subspace).
* :mod:`~vibrogym.plants.beam.plot`: Bode magnitude plots.
"""

from vibrogym.plants.beam.fem import fem_frequency_response, fem_model, simulation_model
from vibrogym.plants.beam.params import DEFAULT_PARAMS, BeamParams
from vibrogym.plants.beam.reduced import (
    DESIGN_MODELS,
    design_model,
    fit_errors,
    method1_model,
    method2_model,
    resonance_peaks,
    subspace_model,
)
from vibrogym.plants.beam.reference import (
    INPUT_NAMES,
    OUTPUT_NAMES,
    reference_frequency_response,
    reference_response,
)

__all__ = [
    "BeamParams",
    "DEFAULT_PARAMS",
    "DESIGN_MODELS",
    "INPUT_NAMES",
    "OUTPUT_NAMES",
    "design_model",
    "fem_frequency_response",
    "fem_model",
    "fit_errors",
    "method1_model",
    "method2_model",
    "reference_frequency_response",
    "reference_response",
    "resonance_peaks",
    "simulation_model",
    "subspace_model",
]
