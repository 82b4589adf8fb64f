"""Pedaling figures against the crank angle (0 = the right crank arm up): one result's crank moment, pedal
angles and pedal forces, and its muscle activity over the revolution; the sweep's comparisons, one panel per p
with the q curves and max-max (one condition, as the seed's figure), or the conditions at one criterion
(``sweep_figures`` writes those of a sweep).
The curves are the ``pedaling`` report's outputs (report.py)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from iid_pin.result import Result
from iid_pin.viz import style
from iid_pin.viz.heatmap import muscle_heat_map

CRANK_TICKS = (0, 90, 180, 270, 360)
CRANK_LABEL = style.label("crank angle after the right TDC", "deg")
Q_CMAP = "viridis"
MAX_MAX = {"color": "k", "linestyle": "--", "label": "max-max"}
REFERENCE_CRITERION = "p2q2"      # the conditions figure's criterion (the seed's best fit), when it was run


def _crank_axis(ax) -> None:
    ax.set_xlim(0.0, 360.0)
    ax.set_xticks(CRANK_TICKS)


def _side(values: np.ndarray, k: int) -> np.ndarray:
    return values[:, k] if values.ndim == 2 else values


def plot_pedaling(result: Result) -> Figure:
    """Crank moment (both pedals and each), pedal angles to the horizontal, and the pedal forces along
    (normal) and across (tangential) the crank arm, against the crank angle."""
    out = result.outputs.values
    x = out["crank_angle"]
    with style.context():
        fig, axes = style.new_figure(3, 1, height=7.6)
        ax = axes[0, 0]
        ax.plot(x, out["crank_moment"], color="k", label="both pedals")
        if "crank_moment_by_leg" in out:
            for k, (side, ls) in enumerate((("right", "-"), ("left", "--"))):
                ax.plot(x, out["crank_moment_by_leg"][:, k], ls, color=style.COLORS["x"], label=side)
        ax.axhline(0.0, color="0.5", linewidth=0.8)
        ax.set_ylabel(style.label("crank moment", "N m"))
        ax.set_title("Crank moment, pedal angle and pedal forces over the revolution")
        ax = axes[1, 0]
        for k, (side, ls) in enumerate((("right", "-"), ("left", "--"))):
            ax.plot(x, _side(out["pedal_angle"], k), ls, color=style.COLORS["com"], label=side)
        ax.set_ylabel(style.label("pedal angle, toe down > 0", "deg"))
        ax = axes[2, 0]
        for key, name, color in (("pedal_force_tangential", "tangential", style.COLORS["x"]),
                                 ("pedal_force_normal", "normal", style.COLORS["z"])):
            if key in out:
                for k, (side, ls) in enumerate((("right", "-"), ("left", "--"))):
                    ax.plot(x, _side(out[key], k), ls, color=color, label=f"{name}, {side}")
        ax.axhline(0.0, color="0.5", linewidth=0.8)
        ax.set_ylabel(style.label("foot force on the pedal", "N"))
        ax.set_xlabel(CRANK_LABEL)
        for row in axes[:, 0]:
            _crank_axis(row)
            row.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    return fig


def plot_activity_revolution(result: Result) -> Figure:
    """Heat map of every muscle's f/N against the crank angle."""
    fig = muscle_heat_map(result, result.outputs.values["crank_angle"], CRANK_LABEL,
                          title="Muscle force over strength over the revolution")
    _crank_axis(fig.axes[0])
    return fig


def _q_colors(qs: list) -> dict:
    cmap = matplotlib.colormaps[Q_CMAP]
    span = max(len(qs) - 1, 1)
    return {q: cmap(0.9 * i / span) for i, q in enumerate(sorted(qs))}


def plot_criteria(curves: list, title: str) -> Figure:
    """The seed's comparison for one condition: crank moment (top) and right pedal angle (bottom) against the
    crank angle, one column per p with a curve per q, and the max-max curve in every column.
    ``curves``: (p, q, Result), p = q = None for max-max."""
    ps = sorted({p for p, _, _ in curves if p is not None})
    colors = _q_colors(sorted({q for p, q, _ in curves if p is not None}))
    max_max = [r for p, _, r in curves if p is None]
    columns = ps or [None]
    with style.context():
        fig, axes = style.new_figure(2, len(columns), height=5.4, width=max(style.FIGURE_WIDTH, 3.0 * len(columns)))
        for j, p in enumerate(columns):
            chosen = sorted(((q, r) for pp, q, r in curves if pp == p and p is not None), key=lambda c: c[0])
            for row, key, unit in ((0, "crank_moment", "N m"), (1, "pedal_angle", "deg")):
                ax = axes[row, j]
                for q, r in chosen:
                    ax.plot(r.outputs.values["crank_angle"], _side(r.outputs.values[key], 0), color=colors[q],
                            label=f"q = {q}")
                for r in max_max:
                    ax.plot(r.outputs.values["crank_angle"], _side(r.outputs.values[key], 0), **MAX_MAX)
                _crank_axis(ax)
                if j == 0:
                    ax.set_ylabel(style.label("crank moment" if row == 0 else "right pedal angle", unit))
            axes[0, j].set_title("max-max" if p is None else f"p = {p}")
            axes[1, j].set_xlabel(CRANK_LABEL if j == 0 else style.label("crank angle", "deg"))
        axes[0, -1].legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
        fig.suptitle(title)
    return fig


def plot_conditions(curves: list, title: str) -> Figure:
    """Crank moment and right pedal angle of several conditions at one criterion. ``curves``: (name, Result)."""
    with style.context():
        fig, axes = style.new_figure(2, 1, height=5.0)
        for name, r in curves:
            for row, key in enumerate(("crank_moment", "pedal_angle")):
                axes[row, 0].plot(r.outputs.values["crank_angle"], _side(r.outputs.values[key], 0), label=name)
        axes[0, 0].set_ylabel(style.label("crank moment", "N m"))
        axes[1, 0].set_ylabel(style.label("right pedal angle", "deg"))
        axes[1, 0].set_xlabel(CRANK_LABEL)
        for ax in axes[:, 0]:
            _crank_axis(ax)
        axes[0, 0].legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
        axes[0, 0].set_title(title)
    return fig


def sweep_figures(cases: list, results: dict, folder: Path, references: dict) -> list:
    """``<condition>_criteria.png`` for each condition (one panel per p, the q curves and max-max),
    ``conditions.png`` (the conditions at one criterion)."""
    written = []
    conditions = list(dict.fromkeys(c.condition.name for c in cases))
    for condition in conditions:
        mine = [c for c in cases if c.condition.name == condition and c.name in results]
        if not mine or mine[0].condition.kind != "pedaling":
            continue
        folder.mkdir(parents=True, exist_ok=True)
        c = mine[0].condition
        title = f"{condition}: {c.cadence:g} rpm, {c.power:g} W" + (f", grade {100 * c.grade:g} %" if c.grade else "")
        fig = plot_criteria([(k.criterion.p, k.criterion.q, results[k.name]) for k in mine], title)
        style.save_png(fig, folder / f"{condition}_criteria.png")
        written.append(folder / f"{condition}_criteria.png")
    names = [c.criterion.name for c in cases]
    criterion = REFERENCE_CRITERION if REFERENCE_CRITERION in names else names[0]
    chosen = [(c.condition.name, results[c.name]) for c in cases if c.criterion.name == criterion and c.name in results]
    if len(chosen) > 1:
        label = next(c.criterion.label for c in cases if c.criterion.name == criterion)
        style.save_png(plot_conditions(chosen, f"Conditions at {label}"), folder / "conditions.png")
        written.append(folder / "conditions.png")
    return written
