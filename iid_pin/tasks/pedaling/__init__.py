"""Seated pedaling (the seed's Example II): the one_revolution goal, the ``pedaling`` outputs and report,
the figures against the crank angle, the validation by crank angle and the cadence/power sweep conditions."""

from iid_pin.goals import CONSTRAINT_ONLY, Goal
from iid_pin.registry import Plot, SweepHooks, lazy
from iid_pin.tasks.pedaling import sweep
from iid_pin.tasks.pedaling.goals import one_revolution
from iid_pin.tasks.pedaling.report import LABELS, pedaling_outputs, pedaling_report

REPORT = "pedaling"
FIGURES = "iid_pin.tasks.pedaling.figures"


def owns(result) -> bool:
    """Whether the result is a pedaling one (its problem selected the ``pedaling`` report)."""
    return REPORT in result.provenance.reports


def register(registry) -> None:
    """Put the pedaling pieces into ``registry``."""
    registry.add("goals", "one_revolution", Goal(one_revolution, {"cadence": "cadence"}, CONSTRAINT_ONLY))
    registry.add("reports", REPORT, pedaling_report)
    registry.add("derived_outputs", REPORT, pedaling_outputs)
    registry.labels.extend(LABELS)
    registry.add("plots", "pedaling", Plot(lazy(f"{FIGURES}:plot_pedaling"), owns))
    registry.add("plots", "activity_revolution", Plot(lazy(f"{FIGURES}:plot_activity_revolution"),
                                                      lambda r: owns(r) and r.forces.muscles.count > 0))
    registry.add("validators", REPORT, lazy("iid_pin.tasks.pedaling.validation:validate_results"))
    registry.add("condition_kinds", sweep.Condition.kind, sweep.CONDITION_KIND)
    registry.add("sweep_hooks", REPORT, SweepHooks(figures=lazy(f"{FIGURES}:sweep_figures")))
