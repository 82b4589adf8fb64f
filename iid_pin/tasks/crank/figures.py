"""Figures of the crank-rotation study: crank angle and normal hand force against time (the seed's two
quantities), for one result or for several start points overlaid (with measured curves dashed), and the
muscle activity of each; ``sweep_figures`` writes those of a sweep."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from iid_pin.result import Result, muscle_ratio
from iid_pin.viz import style

QUANTITIES = (("crank_angle", "crank angle", "deg"), ("hand_force_normal", "normal hand force", "N"),
              ("hand_force_tangential", "tangential hand force", "N"))


def plot_crank(results: dict[str, Result] | Result, references: dict | None = None) -> Figure:
    """Crank angle, normal and tangential hand force against time, one line per result (``{label: Result}``,
    e.g. per start point); ``references`` ({label: {quantity: (time, values)}}) are drawn dashed."""
    if isinstance(results, Result):
        results = {"": results}
    references = references or {}
    with style.context():
        fig, axes = style.new_figure(len(QUANTITIES), 1)
        axes = list(axes[:, 0])
        for i, (label, result) in enumerate(results.items()):
            color = f"C{i}"
            for ax, (name, _, _) in zip(axes, QUANTITIES):
                ax.plot(result.motion.time, result.outputs.values[name], color=color, label=label or None)
                if name in references.get(label, {}):
                    t, v = references[label][name]
                    ax.plot(t, v, color=color, linestyle="--", label=f"{label} measured" if label else "measured")
        for ax, (_, quantity, unit) in zip(axes, QUANTITIES):
            ax.set_ylabel(style.label(quantity, unit))
        if any(results) or references:
            axes[0].legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
        axes[0].set_title("Crank rotation: crank angle (counterclockwise > 0) and hand force on the handle")
        axes[-1].set_xlabel(style.label("time", "s"))
    return fig


def plot_activity(results: dict[str, Result]) -> Figure:
    """Muscle f/N against time, one panel per muscle, one line per result."""
    first = next(iter(results.values()))
    names = first.forces.muscles.names
    rows = max(1, (len(names) + 2) // 3)
    with style.context():
        fig, axes = style.new_figure(rows, 3, height=1.8 * rows + 0.6)
        flat = list(axes.ravel())
        for i, (label, result) in enumerate(results.items()):
            ratio = muscle_ratio(result)
            for k, name in enumerate(names):
                flat[k].plot(result.motion.time, ratio[:, result.forces.muscles.index(name)], color=f"C{i}",
                             label=label or None)
        for k, ax in enumerate(flat):
            if k < len(names):
                ax.set_title(names[k], fontsize=9)
                ax.set_ylim(bottom=0.0)
            else:
                ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel(style.label("time", "s"))
        for ax in axes[:, 0]:
            ax.set_ylabel(style.label("f/N", "1"))
        if len(results) > 1:
            flat[0].legend(frameon=False, fontsize=7)
        fig.suptitle("Muscle activity (force over strength)")
    return fig


def sweep_figures(cases: list, results: dict, folder: Path, references: dict) -> list:
    """``crank_<criterion>.png`` (crank angle and hand forces, a line per condition, measured curves dashed) and
    ``activity_<criterion>.png`` (muscle f/N) for each criterion. ``references``: condition -> measured file."""
    from iid_pin.tasks.crank.sweep import measured_curves

    curves = measured_curves(references)
    written = []
    for criterion in dict.fromkeys(c.criterion.name for c in cases):
        mine = {c.condition.name: results[c.name] for c in cases if c.criterion.name == criterion and c.name in results}
        if not mine:
            continue
        folder.mkdir(parents=True, exist_ok=True)
        for name, fig in ((f"crank_{criterion}.png", plot_crank(mine, curves)),
                          (f"activity_{criterion}.png", plot_activity(mine))):
            style.save_png(fig, folder / name)
            written.append(folder / name)
    return written
