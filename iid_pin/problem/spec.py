"""The problem file (TOML), read strictly into plain dataclasses. See docs/problem_format.md."""

import math
from dataclasses import dataclass, field
from pathlib import Path

from iid_pin.constraints.terms import CONSTRAINTS
from iid_pin.errors import UserError
from iid_pin.objectives.terms import OBJECTIVES
from iid_pin.problem.toml_reader import Table, read_toml, suggest
from iid_pin.transcription.bspline import TRANSCRIPTIONS
from iid_pin.validation.references import reference_body_mass

STRENGTH_MODELS = ("constant", "hill_rigid_tendon")


@dataclass
class TermSpec:
    """One objective or constraint term: its registry name, weight and parameters."""

    term: str
    weight: float
    params: dict
    key: str


@dataclass
class ContactSpec:
    name: str
    frame: str
    heel: str
    toe: str
    friction: float
    pivot: str | None = None          # joint that lifts the heel about the toe (heel rise), if any
    pivot_tolerance: float = 1e-4     # relaxation of pivot angle · M_y/BW = 0 (rad·m)


@dataclass
class ProblemSpec:
    path: Path
    text: str
    name: str
    description: str
    urdf: Path
    fixed_joints: dict           # joint name -> value (SI: rad or m)
    subject: dict                # height (m), mass (kg), optional
    strength: str
    method: str
    intervals: int
    control_points: int
    spline_order: int
    refine_after: float | None
    refine_factor: float
    duration_guess: float
    duration_min: float
    duration_max: float
    initial_posture: dict        # joint -> rad (from degrees in the file)
    initial_free: list
    final_guess: dict            # joint -> rad
    contacts: list
    objectives: list
    constraints: list
    reserve_joints: list
    reserve_weight: float
    reserve_max: float
    solver: dict = field(default_factory=dict)


def _terms(tables: list, registry: dict, kind: str) -> list:
    terms = []
    for t in tables:
        name = t.string("term", required=True)
        if name not in registry:
            raise t.error("term", f"unknown {kind} {name!r}{suggest(name, registry)}; "
                                  f"known: {', '.join(sorted(registry))}")
        weight = t.number("weight", 1.0)
        params = {}
        for pname, default in registry[name].params.items():
            if isinstance(default, (int, float)) and not isinstance(default, bool):
                params[pname] = t.number(pname, default)
            else:
                params[pname] = t.raw(pname, default)
        t.finish()
        terms.append(TermSpec(name, weight, params, t.key))
    return terms


def _degrees(mapping: dict) -> dict:
    return {k: math.radians(v) for k, v in mapping.items()}


def load_problem(path, intervals: int | None = None, method: str | None = None) -> ProblemSpec:
    """Read and check a problem file; ``intervals`` and ``method`` override the file's transcription."""
    path = Path(path)
    data, text = read_toml(path)
    root = Table(data, path, "")

    study = root.table("study")
    name = study.string("name", path.stem)
    description = study.string("description", "")
    study.finish()

    model = root.table("model", required=True)
    urdf = (path.parent / model.string("urdf", required=True)).resolve()
    if not urdf.is_file():
        raise model.error("urdf", f"model file not found: {urdf}")
    fixed = model.number_map("fixed_joints")
    model.finish()

    subject_t = root.table("subject")
    subject = {}
    for key, low, high in (("height", 0.5, 2.5), ("mass", 10.0, 250.0)):
        value = subject_t.number(key, None, low=low, high=high)
        if value is not None:
            subject[key] = value
    weigh_on = subject_t.string("mass_from_reference")
    subject_t.finish()
    if weigh_on is not None:
        if "mass" in subject:
            raise subject_t.error("mass_from_reference", "give either mass or mass_from_reference, not both")
        reference = weigh_on if "/" in weigh_on and not (path.parent / weigh_on).exists() \
            else str(path.parent / weigh_on)
        subject["mass"] = reference_body_mass(reference)

    muscles = root.table("muscles")
    strength = muscles.string("strength", "hill_rigid_tendon", choices=STRENGTH_MODELS)
    muscles.finish()

    tr = root.table("transcription")
    file_method = tr.string("method", "hermite_simpson", choices=TRANSCRIPTIONS)
    file_intervals = tr.number("intervals", 50, low=2, high=2000, integer=True)
    control_points = tr.number("control_points", 12, low=4, high=200, integer=True)
    order = tr.number("order", 4, low=2, high=8, integer=True)
    # optional mesh grading: intervals refine_factor times shorter after the fraction refine_after of T
    refine_after = tr.number("refine_after", None, low=0.05, high=0.95)
    refine_factor = tr.number("refine_factor", 4.0, low=1.0, high=50.0)
    tr.finish()
    if control_points < order:
        raise tr.error("control_points", f"must be >= order ({order})")
    if method is not None and method not in TRANSCRIPTIONS:
        raise UserError(f"unknown transcription {method!r}; known: {', '.join(TRANSCRIPTIONS)}",
                        key="--transcription")
    if intervals is not None and intervals < 2:
        raise UserError("must be >= 2", key="--intervals")

    dur = root.table("duration")
    d_min = dur.number("min", 0.05, low=1e-3)
    d_max = dur.number("max", 2.0, low=1e-3)
    d_guess = dur.number("guess", 0.5 * (d_min + d_max), low=1e-3)
    dur.finish()
    if d_min > d_max:
        raise dur.error("min", f"min ({d_min}) > max ({d_max})")
    if not d_min <= d_guess <= d_max:
        raise dur.error("guess", f"must lie in [min, max] = [{d_min}, {d_max}]")

    init = root.table("initial", required=True)
    posture = _degrees(init.number_map("posture_deg"))
    free = init.string_list("free")
    init.finish()
    final = root.table("final_guess")
    final_posture = _degrees(final.number_map("posture_deg"))
    final.finish()

    contacts = []
    contact_root = root.table("contact")
    for cname in list(contact_root.data):
        c = contact_root.table(cname)
        contacts.append(ContactSpec(cname, c.string("frame", required=True), c.string("heel", required=True),
                                    c.string("toe", required=True), c.number("friction", 0.8, low=0.0),
                                    c.string("heel_rise_joint"), c.number("heel_rise_tolerance", 1e-4, low=0.0)))
        c.finish()
    contact_root.finish()

    objectives = _terms(root.tables("objective"), OBJECTIVES, "objective")
    if not objectives:
        raise UserError("needs at least one [[objective]]", file=path, key="objective")
    constraints = _terms(root.tables("constraint"), CONSTRAINTS, "constraint")

    reserve = root.table("reserve")
    reserve_joints = reserve.string_list("joints")
    reserve_weight = reserve.number("weight", 1.0, low=0.0)
    reserve_max = reserve.number("max", 1000.0, low=0.0)
    reserve.finish()

    sol = root.table("solver")
    solver = {
        "max_iter": sol.number("max_iter", 3000, low=1, integer=True),
        "tol": sol.number("tol", 1e-8, low=1e-14, high=1.0),
        "print_every": sol.number("print_every", 10, low=1, integer=True),
        "linear_solver": sol.string("linear_solver", "mumps", choices=("mumps", "spral", "ma27", "ma57")),
        # compile the per-point functions to C (cached on disk; see iid_pin/problem/native.py)
        "compile": sol.boolean("compile", True),
    }
    sol.finish()
    root.finish()

    return ProblemSpec(
        path=path, text=text, name=name, description=description, urdf=urdf, fixed_joints=fixed,
        subject=subject, strength=strength, method=method or file_method,
        intervals=intervals or file_intervals, control_points=control_points, spline_order=order,
        refine_after=refine_after, refine_factor=refine_factor,
        duration_guess=d_guess, duration_min=d_min, duration_max=d_max, initial_posture=posture,
        initial_free=free, final_guess=final_posture, contacts=contacts, objectives=objectives,
        constraints=constraints, reserve_joints=reserve_joints, reserve_weight=reserve_weight,
        reserve_max=reserve_max, solver=solver)
