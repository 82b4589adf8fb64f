"""Tasks: one folder per kind of study (jump, pedaling, crank), each holding its goals, report, derived
outputs, figures, validation and sweep hooks, and a ``register(registry)`` that puts them into
``iid_pin.registry``. Each task is registered by one entry point of group ``iid_pin.tasks`` in
pyproject.toml (another installed package adds its own tasks the same way, as pytest plugins do).

To add a task (e.g. walking): a folder ``iid_pin/tasks/walking/`` with ``goals.py``, ``report.py`` (and
``figures.py``, ``validation.py``, ``sweep.py`` as it needs) and an ``__init__.py`` whose
``register(registry)`` adds them (copy ``iid_pin/tasks/crank/__init__.py``); then one line in pyproject.toml,
``walking = "iid_pin.tasks.walking"`` under ``[project.entry-points."iid_pin.tasks"]``, and ``pip install -e .``
again. Figures and validation go in through ``iid_pin.registry.lazy("module:function")`` so a solve does not
import them."""
