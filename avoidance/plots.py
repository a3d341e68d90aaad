"""Figures of the fuzzy controller: membership functions (our Fig. 5–8) and control surfaces.

Each function returns a matplotlib Figure built with the object API (no pyplot state, no global
backend switch); the caller saves it. Rendering needs no display: Figure + FigureCanvasAgg.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadavoid.avoidance.membership import ControllerDefinition, Variable

# The paper's symbols (Fig. 4: d = |RB|, θ the supplementary angle at B) on the axes. The
# output is the heading change, Δψ; the paper's α1, α2 decide the turn's side and are no input.
AXIS_LABELS = {
    "distance": "d = |RB|, distance to the nearest keypoint",
    "theta_right": "θ, supplementary angle at B (right turn)",
    "theta_left": "θ, supplementary angle at B (left turn)",
    "heading": "Δψ, heading change (> 0 left)",
}


def axis_label(var: Variable) -> str:
    """The axis label of a variable: its symbol, meaning and unit."""
    return f"{AXIS_LABELS.get(var.name, var.name)} [{var.unit}]"


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _draw_variable(ax: Any, var: Variable, title: str) -> None:
    u = var.universe()
    samples = var.sampled()
    for j, name in enumerate(var.names):
        ax.plot(u, samples[:, j], lw=1.6, label=name)
        # Label at the triangle's centroid: Zero− and Zero+ share their peak.
        x_label = sum(var.breakpoints(name)) / 3.0
        ax.annotate(
            name, (x_label, 1.0), textcoords="offset points", xytext=(0, 4), ha="center", fontsize=8
        )
    ax.set_xlim(var.lo, var.hi)
    ax.set_ylim(0.0, 1.15)
    ax.set_xlabel(axis_label(var))
    ax.set_ylabel("membership μ [-]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def membership_figures(definition: ControllerDefinition) -> dict[str, Any]:
    """One figure per variable, named like the paper's figures: fig5_distance, fig6_theta_right,
    fig7_theta_left, fig8_heading."""
    items = {
        "fig5_distance": (definition.right.distance, "Fig. 5  distance d = |RB|"),
        "fig6_theta_right": (definition.right.angle, "Fig. 6  θ, right turn"),
        "fig7_theta_left": (definition.left.angle, "Fig. 7  θ, left turn (mirror of Fig. 6)"),
        "fig8_heading": (definition.right.heading, "Fig. 8  heading change Δψ (> 0 left)"),
    }
    out = {}
    for key, (var, title) in items.items():
        fig = _figure(6.4, 3.2)
        _draw_variable(fig.add_subplot(1, 1, 1), var, title)
        fig.tight_layout()
        out[key] = fig
    return out


def surface_figure(d: np.ndarray, theta: np.ndarray, z: np.ndarray, turn: str) -> Any:
    """Control surface d × θ → heading change, as a filled contour map with contour lines.

    ``d`` (n_d,), ``theta`` (n_θ,), ``z`` (n_θ, n_d) in m, deg, deg.
    """
    fig = _figure(6.4, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    levels = np.linspace(-90, 90, 37)
    cs = ax.contourf(d, theta, z, levels=levels, cmap="coolwarm_r")
    ax.contour(d, theta, z, levels=levels[::3], colors="k", linewidths=0.4)
    fig.colorbar(cs, ax=ax, label="Δψ, heading change [deg] (> 0 left, < 0 right)")
    ax.set_xlabel("d = |RB| [m]")
    ax.set_ylabel("θ [deg] (> 0: B left of R→T)")
    ax.set_title(
        f"control surface, {turn} turn (Table 2{' mirrored' if turn == 'left' else ''})",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def surface_csv(d: np.ndarray, theta: np.ndarray, z: np.ndarray) -> str:
    """The surface as a CSV grid: header ``theta_deg\\d_m,d0,d1,…``, one row per θ."""
    lines = ["theta_deg\\d_m," + ",".join(f"{v:.6g}" for v in d)]
    for t, row in zip(theta, z, strict=True):
        lines.append(f"{t:.6g}," + ",".join(f"{v:.6f}" for v in row))
    return "\n".join(lines) + "\n"
