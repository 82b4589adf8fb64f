"""Tasks are plug-ins (issue 22 item 1): the core imports no task, and the registry holds each task's pieces."""

import subprocess
import sys

import pytest

from iid_pin.registry import registry
from iid_pin.registry import task_modules

from tests.paths import ROOT
CORE = ("iid_pin.problem.spec", "iid_pin.problem.build", "iid_pin.elements", "iid_pin.goals", "iid_pin.transcription",
        "iid_pin.nlp", "iid_pin.solve.driver", "iid_pin.io.hdf5", "iid_pin.result")


def test_importing_the_core_loads_no_task_module():
    code = ("import sys\n" + "".join(f"import {m}\n" for m in CORE)
            + "print('\\n'.join(m for m in sys.modules if m.startswith('iid_pin.tasks.')))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.stdout.split() == [], f"the core imported task modules: {done.stdout.split()}"


def test_registry_holds_each_tasks_pieces():
    r = registry()
    assert {m.__name__ for m in task_modules()} >= {"iid_pin.tasks.jump", "iid_pin.tasks.pedaling", "iid_pin.tasks.crank"}
    assert {"jump_height", "takeoff", "takeoff_rotation", "no_countermovement"} <= set(r.goals)   # jump
    assert {"one_revolution", "crank_rotation", "muscle_activity", "metabolic_energy"} <= set(r.goals)
    assert set(r.reports) == {"jump", "pedaling", "crank"}
    assert set(r.derived_outputs) == {"pedaling", "crank"}
    assert set(r.plots) == {"pedaling", "activity_revolution", "crank"}
    assert {"crank_angle", "hand_force_normal"} <= set(r.validation_quantities)
    assert list(r.validators) == ["pedaling"] and list(r.condition_kinds) == ["pedaling"]
    assert r.sweep_hooks["crank"].validate is not None and r.sweep_hooks["pedaling"].figures is not None
    keys = [k for k, _ in r.labels]
    assert {"push_off_time", "cadence", "start_angle"} <= set(keys)
    for task in ("jump", "pedaling", "crank"):
        assert r.reports[task].__module__ == f"iid_pin.tasks.{task}.report"


def test_a_name_registered_twice_is_an_error():
    from iid_pin.registry import Registry

    fresh = Registry()
    fresh.add("reports", "walk", print)
    with pytest.raises(ValueError, match="'walk' is registered twice"):
        fresh.add("reports", "walk", print)
