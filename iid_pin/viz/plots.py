"""Figures of one Result: joint angles, COM, contact forces and COP, muscle f/N, objective terms, and the
figures its tasks register (``registry().plots``, e.g. a pedaling result's curves against the crank angle).

Every ``plot_*`` function takes a Result and returns a matplotlib Figure (house style, Agg). The line plots
also accept ``fig=`` (a figure made by the same function) and ``label=`` to overlay a second result or a
measurement on the same axes, which is how validation plots reuse them. `plot_all` writes them as PNGs.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from iid_pin.registry import registry
from iid_pin.result import Result
from iid_pin.viz.chatter import result_chatter
from iid_pin.viz import style
from iid_pin.viz.heatmap import muscle_heat_map

_COMPONENTS = ("x", "y", "z")
_LINESTYLES = ("-", "--", ":", "-.")


def _figure(fig: Figure | None, rows: int, **kwargs):
    """(fig, axes list) — a new house-style figure, or the axes of `fig` when overlaying."""
    if fig is not None:
        return fig, list(fig.axes)
    fig, axes = style.new_figure(rows, 1, **kwargs)
    return fig, list(axes[:, 0])


def _suffix(label: str | None) -> str:
    return f" [{label}]" if label else ""


def plot_joint_angles(result: Result, *, fig: Figure | None = None, label: str | None = None) -> Figure:
    """Joint coordinates over time: angles in degrees (top), translations in m (bottom, if any)."""
    motion = result.motion
    units = motion.config_units
    names = motion.joint_names if motion.nq == motion.nv else [f"q[{i}]" for i in range(motion.nq)]
    angles = [i for i, u in enumerate(units) if u == "rad"]
    lengths = [i for i, u in enumerate(units) if u == "m"]
    groups = [(angles, np.degrees, style.label("joint angle", "deg"))]
    if lengths:
        groups.append((lengths, lambda x: x, style.label("joint translation", "m")))
    with style.context():
        fig, axes = _figure(fig, len(groups))
        for ax, (columns, convert, ylabel) in zip(axes, groups):
            for i in columns:
                ax.plot(result.motion.time, convert(result.motion.q[:, i]), label=names[i] + _suffix(label))
            ax.set_ylabel(ylabel)
            if columns:
                ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), ncols=1 + len(columns) // 12,
                          frameon=False)
            else:
                style.note(ax, "no angular coordinates")
        axes[0].set_title("Joint coordinates")
        axes[-1].set_xlabel(style.label("time", "s"))
    return fig


def plot_com(result: Result, *, fig: Figure | None = None, label: str | None = None) -> Figure:
    """Centre-of-mass height (m) and vertical velocity (m/s) over time."""
    with style.context():
        fig, axes = _figure(fig, 2)
        color = style.COLORS["com"] if label is None else None
        axes[0].plot(result.motion.time, result.motion.com_position[:, 2], color=color,
                     label="COM height" + _suffix(label))
        axes[0].set_ylabel(style.label("COM height", "m"))
        axes[0].set_title("Centre of mass")
        axes[1].plot(result.motion.time, result.motion.com_velocity[:, 2], color=color,
                     label="COM vertical velocity" + _suffix(label))
        axes[1].axhline(0.0, color="0.5", linewidth=0.8)
        axes[1].set_ylabel(style.label("COM vertical velocity", "m/s"))
        axes[1].set_xlabel(style.label("time", "s"))
        if label is not None:
            for ax in axes:
                ax.legend(frameon=False)
    return fig


def plot_grf(result: Result, *, fig: Figure | None = None, label: str | None = None) -> Figure:
    """Contact (ground-reaction) force components in N and centre of pressure in m, per contact."""
    with style.context():
        fig, axes = _figure(fig, 2)
        if result.forces.contacts.count == 0:
            style.note(axes[0], "no contacts in this result")
            style.note(axes[1], "no contacts in this result")
            return fig
        for c, name in enumerate(result.forces.contacts.names):
            ls = _LINESTYLES[c % len(_LINESTYLES)]
            for k, comp in enumerate(_COMPONENTS):
                force = result.forces.contacts.force[:, c, k]
                if comp == "y" and not np.any(np.abs(force) > 1e-9):
                    continue  # the lateral force of a sagittal model is zero: leave it out
                axes[0].plot(result.motion.time, force, ls, color=style.COLORS[comp],
                             label=f"{name} F{comp}" + _suffix(label))
            for k, comp in enumerate(_COMPONENTS[:2]):
                cop = result.forces.contacts.cop[:, c, k]
                if comp == "y" and not np.any(np.abs(np.nan_to_num(cop)) > 1e-9):
                    continue
                axes[1].plot(result.motion.time, cop, ls, color=style.COLORS[comp],
                             label=f"{name} COP {comp}" + _suffix(label))
        axes[0].axhline(0.0, color="0.5", linewidth=0.8)
        axes[0].set_ylabel(style.label("contact force", "N"))
        axes[0].set_title("Contact forces (world frame) and centre of pressure")
        axes[1].set_ylabel(style.label("COP position", "m"))
        axes[1].set_xlabel(style.label("time", "s"))
        for ax in axes:
            ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    return fig


def plot_muscles(result: Result) -> Figure:
    """Heat map of muscle f/N over time, one row per muscle (names as tick labels)."""
    return muscle_heat_map(result, result.motion.time, style.label("time", "s"))


def plot_objective_terms(result: Result) -> Figure:
    """Horizontal bars of the weighted objective terms (they sum to the objective)."""
    terms = result.solve.objective_terms
    with style.context():
        fig, axes = style.new_figure(1, 1, height=max(2.0, 1.2 + 0.35 * len(terms)), sharex=False)
        ax = axes[0, 0]
        ax.set_title(f"Objective = {result.solve.objective:.6g}")
        if not terms:
            style.note(ax, "no objective terms recorded")
            return fig
        names = list(terms)
        values = np.array([terms[n] for n in names])
        y = np.arange(len(names))
        colors = [style.COLORS["x"] if v >= 0 else style.COLORS["z"] for v in values]
        ax.barh(y, values, color=colors)
        ax.set_yticks(y, labels=names)
        ax.set_ylim(len(names) - 0.5, -0.5)
        ax.axvline(0.0, color="0.3", linewidth=0.8)
        ax.margins(x=0.15)  # room for the value labels
        for yi, v in zip(y, values):
            ax.annotate(f"{v:.4g}", (v, yi), xytext=(3 if v >= 0 else -3, 0), textcoords="offset points",
                        ha="left" if v >= 0 else "right", va="center", fontsize=8)
        ax.set_xlabel(style.label("weighted term value", "objective units"))
        ax.grid(axis="y", visible=False)
    return fig


def plot_chatter(result: Result) -> Figure:
    """Bars of each muscle's chattering ratio TV(f/N) / TV_smooth (1 = one smooth rise and fall), with the
    number of point-to-point alternations written beside each bar (see viz/chatter.py)."""
    chatters = result_chatter(result)
    with style.context():
        fig, axes = style.new_figure(1, 1, height=max(2.4, 1.2 + 0.28 * len(chatters)), sharex=False)
        ax = axes[0, 0]
        if not chatters:
            style.note(ax, "no muscles in this result")
            return fig
        y = np.arange(len(chatters))
        ratios = np.array([c.ratio for c in chatters])
        ax.barh(y, np.nan_to_num(ratios), color=style.COLORS["x"])
        ax.axvline(1.0, color="0.3", linewidth=0.8)
        ax.set_yticks(y, labels=[c.muscle for c in chatters])
        ax.set_ylim(len(chatters) - 0.5, -0.5)
        ax.margins(x=0.2)
        for yi, c in zip(y, chatters):
            ax.annotate(f"{c.alternations} alt.", (np.nan_to_num(c.ratio), yi), xytext=(3, 0),
                        textcoords="offset points", ha="left", va="center", fontsize=8)
        ax.set_xlabel(style.label("total variation of f/N over its smooth minimum", "1"))
        ax.set_title("Chattering of muscle activity (1 = smooth)")
        ax.grid(axis="y", visible=False)
    return fig


def _clearances(result: Result) -> list:
    """Names of the avoidance goals whose clearance the result carries (outputs NAME_clearance in m)."""
    return [n[: -len("_clearance")] for n in result.outputs.values
            if n.endswith("_clearance") and result.outputs.units.get(n) == "m"]


def plot_clearance(result: Result, *, fig: Figure | None = None, label: str | None = None) -> Figure:
    """Clearance of every avoidance goal over time (distance minus radii, m), with its margin when the summary
    has it: where the curve meets the margin the constraint is active."""
    with style.context():
        fig, axes = _figure(fig, 1)
        ax = axes[0]
        for name in _clearances(result):
            line, = ax.plot(result.motion.time, result.outputs.values[f"{name}_clearance"], label=name + _suffix(label))
            margin = result.summary.values.get(f"{name}_margin")
            if margin is not None:
                ax.axhline(margin, color=line.get_color(), linestyle="--", linewidth=0.8, label=f"{name} margin")
        ax.set_xlabel(style.label("time", "s"))
        ax.set_ylabel(style.label("clearance", "m"))
        ax.legend(frameon=False)
        ax.set_title("Obstacle and self avoidance: clearance")
    return fig


#: File stem -> (figure function, whether the result has data for it): the generic figures.
FIGURES: tuple[tuple[str, Callable[[Result], Figure], Callable[[Result], bool]], ...] = (
    ("joint_angles", plot_joint_angles, lambda r: True),
    ("com", plot_com, lambda r: True),
    ("grf", plot_grf, lambda r: r.forces.contacts.count > 0),
    ("muscles", plot_muscles, lambda r: r.forces.muscles.count > 0),
    ("chatter", plot_chatter, lambda r: r.forces.muscles.count > 0),
    ("objective", plot_objective_terms, lambda r: bool(r.solve.objective_terms)),
    ("clearance", plot_clearance, lambda r: bool(_clearances(r))),
)


def figures() -> tuple:
    """The generic figures, then those the tasks register, as (stem, function, applies)."""
    return FIGURES + tuple((stem, p.function, p.applies) for stem, p in registry().plots.items())


def plot_all(result: Result, out_dir: str | os.PathLike, progress: Callable[[str], None] | None = print
             ) -> list[Path]:
    """Write every figure with data as ``out_dir/<name>.png`` (atomically); return the written paths.

    Creates `out_dir` if needed. `progress` receives one line per figure (None: silent).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda line: None)
    written = []
    chosen = figures()
    for i, (stem, make, has_data) in enumerate(chosen, start=1):
        path = out / f"{stem}.png"
        if not has_data(result):
            say(f"[{i}/{len(chosen)}] skipped {path.name}: nothing to plot in this result")
            continue
        fig = make(result)
        style.save_png(fig, path)
        written.append(path)
        say(f"[{i}/{len(chosen)}] wrote {path}")
    return written
