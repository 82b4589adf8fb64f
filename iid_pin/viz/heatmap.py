"""The muscle-activity heat map shared by the time and the crank-angle figures."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from iid_pin.result import Result, muscle_ratio
from iid_pin.viz import style


def muscle_heat_map(result: Result, x: np.ndarray, xlabel: str, title: str = "Muscle force over strength") -> Figure:
    """Heat map of muscle f/N at the points ``x`` (time, crank angle, ...), one row per muscle."""
    nm = result.forces.muscles.count
    with style.context():
        fig, axes = style.new_figure(1, 1, height=max(2.4, 1.2 + 0.28 * nm))
        ax = axes[0, 0]
        if nm == 0:
            style.note(ax, "no muscles in this result")
            return fig
        ratio = np.ma.masked_invalid(muscle_ratio(result).T)
        edges = np.concatenate([[x[0]], 0.5 * (x[1:] + x[:-1]), [x[-1]]]) if x.size > 1 else np.array(
            [x[0] - 0.5, x[0] + 0.5])
        mesh = ax.pcolormesh(edges, np.arange(nm + 1) - 0.5, ratio, cmap=style.MUSCLE_CMAP, vmin=0.0,
                             vmax=1.0, shading="flat")
        ax.set_yticks(np.arange(nm), labels=result.forces.muscles.names)
        ax.set_ylim(nm - 0.5, -0.5)
        ax.grid(False)
        ax.set_xlabel(xlabel)
        ax.set_title(title)
        fig.colorbar(mesh, ax=ax, label=style.label("f/N", "1"))
    return fig
