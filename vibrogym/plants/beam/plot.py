"""Bode magnitude plot of the beam: reference, simulation model and design models.

Example
-------
>>> from vibrogym.plants.beam.plot import plot_bode_magnitude
>>> plot_bode_magnitude("beam_bode.png")  # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vibrogym.errors import check_choice
from vibrogym.plants.beam.fem import simulation_model
from vibrogym.plants.beam.params import BeamParams
from vibrogym.plants.beam.reduced import DESIGN_MODELS, design_model
from vibrogym.plants.beam.reference import OUTPUT_NAMES, reference_frequency_response


def plot_bode_magnitude(
    path,
    params: BeamParams | None = None,
    models=DESIGN_MODELS,
    output: str = "strain",
    omega=None,
    include_simulation: bool = True,
    dpi: int = 120,
) -> Path:
    """Write a PNG with ``|G_u|`` and ``|G_d|`` of the reference and the chosen models.

    Parameters
    ----------
    path : str or Path
        Output file (PNG).
    params : BeamParams, optional
    models : sequence of str
        Design models to overlay (names of :data:`~vibrogym.plants.beam.reduced.DESIGN_MODELS`).
    output : {"strain", "deflection_sensor", "deflection_tip"}
    omega : array_like, optional
        Frequencies (rad/s); default 0.1 to 1e4 rad/s, as the thesis' Fig. 5.6.
    include_simulation : bool
        Also draw the simulation (converged FE) model.

    Returns
    -------
    Path of the written file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    check_choice("output", output, OUTPUT_NAMES)
    for name in models:
        check_choice("models", name, DESIGN_MODELS)
    w = np.geomspace(0.1, 1e4, 1500) if omega is None else np.asarray(omega, dtype=float)
    o = OUTPUT_NAMES.index(output)
    curves = [("reference (exact)", reference_frequency_response(w, params)[:, o, :], "k-")]
    if include_simulation:
        sim = simulation_model(params).frequency_response(w, "all")[:, o, :]
        curves.append(("simulation (FE, residualized)", sim, "C7--"))
    for i, name in enumerate(models):
        H = design_model(name, params).frequency_response(w, "all")[:, o, :]
        curves.append((name, H, f"C{i}-"))
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    unit = "-" if output == "strain" else "m"
    for j, (ax, label) in enumerate(
        zip(axes, (f"|{output} / u| ({unit}/V)", f"|{output} / d| ({unit}/N)"))
    ):
        for name, H, style in curves:
            ax.loglog(w, np.abs(H[:, j]), style, lw=1.2, label=name)
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("angular frequency (rad/s)")
    fig.suptitle("Viscoelastic piezo-laminated beam")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
