"""Crank rotation with the arm (the seed's Example III): the crank_rotation goal, the ``crank`` outputs and
report, its figures, and the study's validation against measured curves per start point in a sweep
(``iid-pin sweep problems/crank_rotation_study.toml --reference-dir DIR``)."""

from iid_pin.goals import CONSTRAINT_ONLY, Goal
from iid_pin.registry import Plot, SweepHooks, lazy
from iid_pin.tasks.crank.goals import ROTATION_DEG, START_POINTS, crank_rotation, rotation_guess
from iid_pin.tasks.crank.report import LABELS, crank_outputs, crank_report

REPORT = "crank"
#: outputs compared over time by ``iid-pin validate`` (the seed's crank-rotation table): (row label, unit)
VALIDATION_QUANTITIES = {"crank_angle": ("Crank angle", "deg"), "crank_rotation": ("Crank rotation", "deg"),
                         "hand_force_normal": ("Normal hand contact force", "N"),
                         "hand_force_tangential": ("Tangential hand contact force", "N")}


def owns(result) -> bool:
    """Whether the result is a crank-rotation one (its problem selected the ``crank`` report)."""
    return REPORT in result.provenance.reports


def register(registry) -> None:
    """Put the crank pieces into ``registry``."""
    registry.add("goals", "crank_rotation", Goal(
        crank_rotation, {"crank": "crank", "start": "A", "start_points": dict(START_POINTS), "angle": ROTATION_DEG,
                         "loop": None, "rest_acceleration": False}, CONSTRAINT_ONLY, guess=rotation_guess))
    registry.add("reports", REPORT, crank_report)
    registry.add("derived_outputs", REPORT, crank_outputs)
    registry.labels.extend(LABELS)
    for name, row in VALIDATION_QUANTITIES.items():
        registry.add("validation_quantities", name, row)
    registry.add("plots", "crank", Plot(lazy("iid_pin.tasks.crank.figures:plot_crank"), owns))
    registry.add("sweep_hooks", REPORT, SweepHooks(figures=lazy("iid_pin.tasks.crank.figures:sweep_figures"),
                                                   validate=lazy("iid_pin.tasks.crank.sweep:validate")))
