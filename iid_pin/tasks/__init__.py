"""Tasks: one folder per kind of study (jump, pedaling, crank), each holding its goals, report, derived
outputs, figures, validation and sweep hooks, and a ``register(registry)`` that puts them into
``iid_pin.registry``. The built-in tasks are listed here; a third-party package adds one through an entry
point of group ``iid_pin.tasks`` naming its module.

To add a task (e.g. walking): a folder ``iid_pin/tasks/walking/`` with ``goals.py``, ``report.py`` (and
``figures.py``, ``validation.py``, ``sweep.py`` as it needs) and an ``__init__.py`` whose
``register(registry)`` adds them (copy ``iid_pin/tasks/crank/__init__.py``); then one line here, its module
name in ``BUILTIN``. Figures and validation go in through ``iid_pin.registry.lazy("module:function")`` so a solve does
not import them."""

import importlib
from importlib.metadata import entry_points

BUILTIN = ("iid_pin.tasks.jump", "iid_pin.tasks.pedaling", "iid_pin.tasks.crank")
ENTRY_POINT_GROUP = "iid_pin.tasks"


def task_modules() -> list:
    """The task modules, built-in ones first, then those of installed packages' entry points."""
    modules = [importlib.import_module(name) for name in BUILTIN]
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        module = entry.load()
        if module not in modules:
            modules.append(module)
    return modules
