"""One figure and scene style for the whole project: sizes, fonts, colours, unit-bearing labels, PNG saving.

Figures are plain ``matplotlib.figure.Figure`` objects rendered by Agg (no pyplot, no GUI, no global
figure registry), so plotting works on headless machines and inside tests.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from iid_pin.base.atomic import atomic_path

#: Figure width (inches) of one full-width figure, and height of one row of axes.
FIGURE_WIDTH = 7.0
ROW_HEIGHT = 2.4
#: Resolution of written PNG files.
DPI = 150

#: Colours of recurring quantities (matplotlib colour strings); the same in plots and in the 3D scene.
COLORS = {
    "x": "#1f77b4",        # forward component
    "y": "#7f7f7f",        # lateral component
    "z": "#d62728",        # vertical component
    "com": "#ff7f0e",      # centre of mass
    "force": "#2ca02c",    # ground-reaction / contact force
    "segment": "#4a7fb5",  # body segments drawn as capsules
    "floor": "#c8c8c8",
    "environment": "#8c564b",
    "muscle_off": "#9a9a9a",  # a muscle with no force data
}
#: Sequential colour map of muscle f/N (0 = relaxed, 1 = at its strength); heat map and 3D muscles alike.
MUSCLE_CMAP = "plasma"

#: matplotlib rc settings applied while a figure is built (see `context`).
RC = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.5,
    "figure.dpi": 100,
    "savefig.dpi": DPI,
}


@contextlib.contextmanager
def context() -> Iterator[None]:
    """Apply the project's rc settings while building a figure (restored on exit)."""
    with matplotlib.rc_context(RC):
        yield


def new_figure(rows: int = 1, cols: int = 1, *, height: float | None = None, sharex: bool = True,
               width: float = FIGURE_WIDTH):
    """A Figure with a grid of axes sized to the house style: returns (fig, axes) with axes a 2D array.

    Call inside `context()` so the rc settings apply to what is drawn.
    """
    fig = Figure(figsize=(width, height if height is not None else ROW_HEIGHT * rows + 0.6),
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def label(quantity: str, unit: str) -> str:
    """Axis label with its unit, e.g. ``label("time", "s") -> "time (s)"``; unit "1" means dimensionless."""
    return f"{quantity} ({unit})" if unit else quantity


def note(ax, text: str) -> None:
    """Write a centred grey note on empty axes (e.g. "no muscles in this result")."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.grid(False)


def rgba(color: str, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """A matplotlib colour string as an (r, g, b, a) tuple in 0..1."""
    r, g, b, _ = matplotlib.colors.to_rgba(color)
    return (r, g, b, alpha)


def muscle_colors(levels: int) -> list[tuple[float, float, float, float]]:
    """`levels` colours of MUSCLE_CMAP, from f/N = 0 to f/N = 1 (bin centres)."""
    cmap = matplotlib.colormaps[MUSCLE_CMAP]
    return [tuple(float(c) for c in cmap((k + 0.5) / levels)) for k in range(levels)]


def save_png(fig: Figure, path: str | os.PathLike) -> None:
    """Write `fig` as PNG atomically (temporary file in the same directory, then os.replace)."""
    with atomic_path(path) as temp:
        fig.savefig(temp, format="png", dpi=DPI)
