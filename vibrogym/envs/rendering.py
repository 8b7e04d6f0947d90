"""Headless rendering helpers (matplotlib's Agg canvas; no display needed)."""

from __future__ import annotations

import numpy as np


def new_figure(width_px: int = 480, height_px: int = 480, dpi: int = 80):
    """A matplotlib figure on an Agg canvas (never touches pyplot's global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def figure_to_rgb(fig) -> np.ndarray:
    """Draw ``fig`` and return its pixels as an ``(H, W, 3)`` uint8 array."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def draw_inverted_l(
    nodes, displacement, amplification, patch_nodes, voltages, tip_mass, time_s
) -> np.ndarray:
    """Frame of the inverted-L: undeformed (grey), deformed x ``amplification`` (black),
    the PZT patches coloured by their voltage, the payload as a square sized by its mass."""
    fig = new_figure()
    ax = fig.add_axes([0.08, 0.08, 0.88, 0.84])
    xy = nodes * 1e3
    deformed = (nodes + amplification * displacement) * 1e3
    ax.plot(xy[:, 0], xy[:, 1], color="0.8", lw=2)
    ax.plot(deformed[:, 0], deformed[:, 1], color="k", lw=2)
    for k, (i, j) in enumerate(patch_nodes):
        seg = deformed[i : j + 1]
        is_actuator = k % 2 == 0
        colour = "tab:red" if is_actuator else "tab:blue"
        ax.plot(seg[:, 0], seg[:, 1], color=colour, lw=6, alpha=0.7)
        if is_actuator:
            ax.annotate(
                f"{voltages[k // 2]:+.0f} V",
                seg.mean(axis=0),
                fontsize=9,
                xytext=(6, 6),
                textcoords="offset points",
                color=colour,
            )
    tip = deformed[-1]
    ax.plot(tip[0], tip[1], "s", ms=6 + 600 * tip_mass, color="tab:orange")
    ax.set_title(
        f"t = {time_s:5.2f} s   payload {tip_mass * 1e3:.1f} g   deflection x{amplification:g}",
        fontsize=10,
    )
    ax.set_xlim(-40, 140)
    ax.set_ylim(-20, 140)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    return figure_to_rgb(fig)
