"""Goals: objective and constraint terms, looked up by the ``term`` of a problem file's ``[[objective]]`` or
``[[constraint]]`` table in ``iid_pin.registry.registry().goals`` (the generic ones below plus each task's).
A goal with a value can be a cost (weight · value) or a constraint (lower <= value <= upper), as OpenSim
Moco's ``mode``; a goal without one only adds constraints."""

import functools
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable

from iid_pin.goals import avoidance, effort, generic, metabolics, periodicity, speed, tracking

BOTH, CONSTRAINT_ONLY = ("cost", "constraint"), ("constraint",)


@dataclass(frozen=True)
class Goal:
    function: Callable
    params: dict                  # parameter name -> default
    modes: tuple = BOTH
    releases_final_acceleration: bool = False   # the final point is an instant (take-off): see collocation.py
    guess: Callable | None = None   # params -> {joint: (start, end)}: the straight-line guess of those joints (rad)
    outputs: Callable | None = None  # (result, built, params, name) -> {output: (values, unit, dims, labels, text)}
    summary: Callable | None = None  # (result, params, name) -> ({key: value}, {key: unit}): headline numbers

    @property
    def doc(self) -> str:
        return self.function.__doc__ or ""


_MUSCLE = {"muscles": None, "normalize": "strength"}

GENERIC_GOALS = MappingProxyType({
    "muscle_activity": Goal(generic.muscle_activity, {"p": 2.0, "q": 2.0, **_MUSCLE}),
    "muscle_effort": Goal(generic.muscle_effort, {"p": 2.0, **_MUSCLE, "divide_by_displacement": False}),
    "max_max": Goal(generic.max_max, {"upper_bound": 10.0, **_MUSCLE}),
    "acceleration_smoothing": Goal(generic.acceleration_smoothing, {}),
    "duration": Goal(generic.duration, {}),
    "static_start": Goal(generic.static_start, {"joints": None}, CONSTRAINT_ONLY),
    "final_rest": Goal(generic.final_rest, {"joints": None}, CONSTRAINT_ONLY),
    "initial_rest": Goal(generic.initial_rest, {"joints": None}, CONSTRAINT_ONLY),
    "final_posture": Goal(generic.final_posture, {"posture": None}, CONSTRAINT_ONLY),
    "monotonic": Goal(generic.monotonic, {"increasing": [], "decreasing": []}, CONSTRAINT_ONLY),
    # time constants: De Groote et al. 2016 (Ann Biomed Eng 44:2922), OpenSim DeGrooteFregly2016Muscle defaults
    "activation_dynamics": Goal(generic.activation_dynamics,
                                {"activation_time": 0.015, "deactivation_time": 0.060, "muscles": None},
                                CONSTRAINT_ONLY),
    "obstacle_avoidance": Goal(avoidance.obstacle_avoidance, {"body": None, "obstacle": None, "margin": 0.0,
                                                              "samples": 5}, CONSTRAINT_ONLY,
                               outputs=functools.partial(avoidance.clearance_outputs, self_avoidance=False),
                               summary=avoidance.clearance_summary),
    "self_avoidance": Goal(avoidance.self_avoidance, {"body": None, "other": None, "margin": 0.0}, CONSTRAINT_ONLY,
                           outputs=functools.partial(avoidance.clearance_outputs, self_avoidance=True),
                           summary=avoidance.clearance_summary),
    "metabolic_energy": Goal(metabolics.metabolic_energy, dict(metabolics.MARGARIA_PARAMS)),
    "bhargava_energy": Goal(metabolics.bhargava_energy, dict(metabolics.BHARGAVA_PARAMS)),
    "force_rate_energy": Goal(metabolics.force_rate_cost, dict(metabolics.FORCE_RATE_PARAMS)),
    # gait (OpenSim Moco's example2DWalking): docs/problem_format.md, docs/formulation.md
    "periodicity": Goal(periodicity.periodicity, dict(periodicity.PERIODICITY_PARAMS), CONSTRAINT_ONLY),
    "average_speed": Goal(speed.average_speed, dict(speed.SPEED_PARAMS)),
    "control_effort": Goal(effort.control_effort, dict(effort.EFFORT_PARAMS)),
    "coordinate_tracking": Goal(tracking.coordinate_tracking, dict(tracking.COORDINATE_TRACKING_PARAMS)),
    "force_tracking": Goal(tracking.force_tracking, dict(tracking.FORCE_TRACKING_PARAMS)),
})
