"""The registries the core looks task pieces up in: goals, reports, derived outputs, printed labels, per-result
figures, ``iid-pin validate`` hooks, sweep condition kinds and the sweep's per-task figures and validation.

``registry()`` fills them once: the generic goals, then every task module named by an entry point of group
``iid_pin.tasks`` (the built-in ones in this package's pyproject.toml, and those of other installed packages),
each through its ``register(registry)``.
The core imports no task: it calls ``registry()`` when it needs one, so importing the core loads none.

What a task registers (keyed by its report name where the piece belongs to the task's results, which name
their reports in ``result.provenance.reports``):

- ``goals``: term -> ``iid_pin.goals.Goal``
- ``reports``: report name -> ``f(result, built) -> (values, units)``, the headline numbers
- ``derived_outputs``: report name -> ``f(result, built) -> {name: (values, unit, dims, labels, description)}``
  (computed after the solve, before the report runs)
- ``labels``: (summary key, printed label) in print order, for ``iid-pin solve``
- ``plots``: file stem -> ``Plot`` (``iid-pin plot``)
- ``validation_quantities``: output name -> (row label, unit): per-point outputs ``iid-pin validate``
  compares under their own name with a reference column of that name
- ``validators``: report name -> ``f(args, results, quantities) -> exit code``: ``iid-pin validate`` of such
  results (``results``: [(source, Result)]; ``quantities``: the ``--quantity`` names or None) when the task
  compares them its own way (a sweep's folder of them too)
- ``condition_kinds``: kind name -> ``ConditionKind`` (sweep study files)
- ``sweep_hooks``: report name -> ``SweepHooks`` (figures and validation across a sweep's cases)
"""

from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Callable


@dataclass(frozen=True)
class Plot:
    """A per-result figure: ``function(result) -> Figure``, drawn when ``applies(result)``."""

    function: Callable
    applies: Callable


@dataclass(frozen=True)
class ConditionKind:
    """A kind of sweep condition, chosen by the keys of a ``[conditions.NAME]`` table.

    ``read(name, table) -> condition`` (an object with ``name``, ``kind``, ``description``, ``columns``
    (CSV headers), ``cells()`` and ``overrides()``); ``check_base(problem, study_file)`` checks the base problem;
    ``markdown_columns``: (summary key, header) of the summary's Markdown table (empty: every headline number);
    ``findings(rows) -> [str]``: notes across the criteria."""

    keys: tuple
    label: str
    read: Callable
    check_base: Callable | None = None
    markdown_columns: tuple = ()
    findings: Callable | None = None


@dataclass(frozen=True)
class SweepHooks:
    """A task's part of ``iid-pin sweep``, over the converged cases whose results carry its report.

    ``figures(cases, results, folder, references) -> [Path]``; ``validate(cases, results, references, out_dir)
    -> ([Path], text)`` writes a validation table (``results``: case name -> Result; ``references``: condition
    name -> measured file, from ``--reference-dir``, empty without it)."""

    figures: Callable | None = None
    validate: Callable | None = None


@dataclass
class Registry:
    """The filled registries (see the module docstring)."""

    goals: dict = field(default_factory=dict)
    reports: dict = field(default_factory=dict)
    derived_outputs: dict = field(default_factory=dict)
    labels: list = field(default_factory=list)
    plots: dict = field(default_factory=dict)
    validation_quantities: dict = field(default_factory=dict)
    validators: dict = field(default_factory=dict)
    condition_kinds: dict = field(default_factory=dict)
    sweep_hooks: dict = field(default_factory=dict)

    def add(self, table: str, name: str, value) -> None:
        """Register ``value`` as ``name`` in ``table``; a name taken twice is an error naming both."""
        entries = getattr(self, table)
        if name in entries:
            raise ValueError(f"{table} {name!r} is registered twice")
        entries[name] = value


def lazy(target: str) -> Callable:
    """The function ``"module:name"``, imported when first called: a task's figures and validation stay out
    of a solve (and matplotlib with them)."""
    module, _, name = target.partition(":")

    def call(*args, **kwargs):
        return getattr(importlib.import_module(module), name)(*args, **kwargs)

    call.__name__, call.__qualname__ = name, target
    return call


ENTRY_POINT_GROUP = "iid_pin.tasks"


def task_modules() -> list:
    """The task modules: every entry point of group ``iid_pin.tasks`` (this package's own in pyproject.toml,
    then those of other installed packages), in name order."""
    entries = sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
    if not entries:
        raise RuntimeError(f"no task is registered (entry points {ENTRY_POINT_GROUP!r}): install the package "
                           "with `pip install -e .` so that its tasks are found")
    return [entry.load() for entry in entries]


@functools.cache
def registry() -> Registry:
    """The registries, filled on first use: generic goals, then each task's ``register``."""
    from iid_pin.goals import GENERIC_GOALS

    filled = Registry(goals=dict(GENERIC_GOALS))
    for module in task_modules():
        module.register(filled)
    return filled
