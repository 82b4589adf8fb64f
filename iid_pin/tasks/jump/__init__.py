"""The squat jump task: its goals, the ``jump`` report and its printed labels; the take-off analysis
(``takeoff.py``) is used by scripts/takeoff_posture.py."""

from iid_pin.goals import CONSTRAINT_ONLY, Goal
from iid_pin.tasks.jump import goals
from iid_pin.tasks.jump.report import LABELS, jump_report


def register(registry) -> None:
    """Put the jump's goals, report and labels into ``registry``."""
    registry.add("goals", "jump_height", Goal(goals.jump_height, {}))
    registry.add("goals", "no_countermovement", Goal(goals.no_countermovement, {}, CONSTRAINT_ONLY))
    registry.add("goals", "takeoff_rotation", Goal(goals.takeoff_rotation, {"limit": 0.0, "axes": ["y"]},
                                                   CONSTRAINT_ONLY))
    registry.add("goals", "takeoff", Goal(goals.takeoff, {"contact": None}, CONSTRAINT_ONLY,
                                          releases_final_acceleration=True))
    registry.add("reports", "jump", jump_report)
    registry.labels.extend(LABELS)
