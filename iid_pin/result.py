"""The result of one solve: plain numpy data with units, shared by solvers, writers, plots and validation.

Shapes use N = number of nodes, nq / nv = configuration / velocity dimension, nm = muscles, nc = contacts.
All arrays are float64, SI units, world frame (x forward, y left, z up).
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field

import numpy as np

#: Allowed units of one velocity coordinate (``Result.joint_units``).
JOINT_UNITS = ("rad", "m")

# Derived per-column units, keyed by the coordinate's unit.
_V_UNIT = {"rad": "rad/s", "m": "m/s"}
_A_UNIT = {"rad": "rad/s^2", "m": "m/s^2"}
_TAU_UNIT = {"rad": "N m", "m": "N"}
_MOMENT_ARM_UNIT = {"rad": "m", "m": "1"}  # r = -dL/dq: m/rad (= m) for revolute, m/m for prismatic


@dataclass(frozen=True, eq=False, kw_only=True)
class Result:
    """Everything one solve produced, node by node (see docs/hdf5_schema.md for the file layout).

    Kinematics and dynamics
      time (N,) s: node times, t[0] = 0, t[-1] = final time (take-off for jumps).
      joint_names [nv]: the model's velocity coordinates (Pinocchio joint names, 1-dof each for our models).
      joint_units [nv]: "rad" (revolute) or "m" (prismatic) per velocity coordinate; see `units_from_model`.
      q (N, nq), v (N, nv) rad/s|m/s, a (N, nv) rad/s^2|m/s^2.
      q_units [nq] or None: only when nq != nv (free flyer, unbounded revolute); None means = joint_units.
      muscle_names [nm]; muscle_force, muscle_strength (the bound N_i), muscle_length: (N, nm) N, N, m.
      muscle_moment_arm (N, nm, nv) m (m/m for prismatic coordinates): r = -dL/dq, tau_muscle = sum_i r_i f_i.
      contact_names [nc]; contact_force (N, nc, 3) N, contact_moment (N, nc, 3) N m about the contact frame
      origin, contact_cop (N, nc, 3) m (NaN where the normal force is ~0); all in world coordinates.
      tau_muscle, tau_contact, tau_reserve (N, nv) N m|N: generalized forces by source, rnea(q, v, a) = sum.
      com_position (N, 3) m, com_velocity (N, 3) m/s; gravity (3,) m/s^2.
      Muscle / contact arrays may be omitted (None) when the corresponding name list is empty.

    Objective, headline numbers, solver
      objective; objective_terms {name: weighted value}, summing to objective.
      summary {name: value} with summary_units {name: unit} for the same keys (use "1" if dimensionless).
      constraint_violations {constraint name: worst violation} (in the constraint's own units).
      solver ("ipopt", "complex", ...), status, converged, iterations, wall_time s, transcription, n_intervals;
      midpoint_acceleration: Hermite–Simpson's midpoint scheme as solved ("free" or "linear"; "" otherwise).

    Problem-declared outputs, parameters and reports (keys become HDF5 names: no "/")
      outputs {name: array} whose first axis is the node axis (N, ...), e.g. pedal_force_left (N, 3);
      output_units {name: unit} and output_dims {name: one label per axis, the first "node"} for every output;
      output_labels {name: names along the last axis} optional (outputs of 2+ axes only);
      output_descriptions {name: text} optional (missing ones become "").
      parameters {name: value used in the solve} with parameter_units and parameter_free (True = optimized
      design variable, False = fixed) for every parameter; parameter_descriptions optional (as outputs).
      reports: names of the summary reports the problem selected, e.g. ["jump"].

    Outer loop (solver "complex")
      outer: an OuterHistory (vertices and values of every iteration, every evaluation) or None; the rest
      of the Result is then the inner solution at the best vertex.

    Sweep case (``iid-pin sweep``)
      case {"study", "case", "condition", "criterion", "problem_sha256": text}: which case of which study the
      result is; {} for a single solve.

    Provenance
      problem_text, problem_path; model_path, model_sha256 (the URDF, muscles inside it, see `file_sha256`);
      subject {"height": m, "mass": kg} used for scaling ({} if none); notes (free text).

    The object is frozen: build a changed copy with ``dataclasses.replace``. Call `validate()` to check shapes
    (writers do).
    """

    time: np.ndarray
    joint_names: list[str]
    joint_units: list[str]
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau_muscle: np.ndarray
    tau_contact: np.ndarray
    tau_reserve: np.ndarray
    com_position: np.ndarray
    com_velocity: np.ndarray
    objective: float
    q_units: list[str] | None = None
    muscle_names: list[str] = field(default_factory=list)
    muscle_force: np.ndarray | None = None
    muscle_strength: np.ndarray | None = None
    muscle_length: np.ndarray | None = None
    muscle_moment_arm: np.ndarray | None = None
    contact_names: list[str] = field(default_factory=list)
    contact_force: np.ndarray | None = None
    contact_moment: np.ndarray | None = None
    contact_cop: np.ndarray | None = None
    objective_terms: dict[str, float] = field(default_factory=dict)
    summary: dict[str, float] = field(default_factory=dict)
    summary_units: dict[str, str] = field(default_factory=dict)
    constraint_violations: dict[str, float] = field(default_factory=dict)
    solver: str = ""
    status: str = ""
    converged: bool = False
    iterations: int = 0
    wall_time: float = math.nan
    transcription: str = ""
    midpoint_acceleration: str = ""   # Hermite–Simpson: "free" or "linear" as solved; else ""
    n_intervals: int | None = None
    problem_text: str = ""
    problem_path: str = ""
    model_path: str = ""
    model_sha256: str = ""
    subject: dict[str, float] = field(default_factory=dict)
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    notes: str = ""
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    output_units: dict[str, str] = field(default_factory=dict)
    output_dims: dict[str, list[str]] = field(default_factory=dict)
    output_labels: dict[str, list[str]] = field(default_factory=dict)
    output_descriptions: dict[str, str] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)
    parameter_units: dict[str, str] = field(default_factory=dict)
    parameter_free: dict[str, bool] = field(default_factory=dict)
    parameter_descriptions: dict[str, str] = field(default_factory=dict)
    reports: list[str] = field(default_factory=list)
    outer: OuterHistory | None = None
    case: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        """Normalize types: float64 arrays, str lists, float dicts; fill omitted muscle/contact arrays."""
        put = object.__setattr__
        for name in ARRAY_FIELDS:
            value = getattr(self, name)
            if value is not None:
                put(self, name, np.array(value, dtype=float))
        for name in ("joint_names", "joint_units", "muscle_names", "contact_names"):
            put(self, name, [str(s) for s in getattr(self, name)])
        if self.q_units is not None:
            put(self, "q_units", [str(s) for s in self.q_units])
        for name in ("objective_terms", "summary", "constraint_violations", "subject"):
            put(self, name, {str(k): float(val) for k, val in getattr(self, name).items()})
        put(self, "summary_units", {str(k): str(u) for k, u in self.summary_units.items()})
        put(self, "outputs", {str(k): np.array(x, dtype=float) for k, x in self.outputs.items()})
        put(self, "parameters", {str(k): float(x) for k, x in self.parameters.items()})
        put(self, "parameter_free", {str(k): bool(x) for k, x in self.parameter_free.items()})
        for name in ("output_units", "parameter_units"):
            put(self, name, {str(k): str(u) for k, u in getattr(self, name).items()})
        for name in ("output_dims", "output_labels"):
            put(self, name, {str(k): [str(s) for s in x] for k, x in getattr(self, name).items()})
        for name, keys in (("output_descriptions", self.outputs), ("parameter_descriptions", self.parameters)):
            given = {str(k): str(text) for k, text in getattr(self, name).items()}
            put(self, name, {k: "" for k in keys} | given)
        put(self, "reports", [str(s) for s in self.reports])
        put(self, "case", {str(k): str(v) for k, v in self.case.items()})
        for name in ("solver", "status", "transcription", "midpoint_acceleration", "problem_text", "problem_path",
                     "model_path", "model_sha256", "notes"):
            put(self, name, str(getattr(self, name)))
        put(self, "objective", float(self.objective))
        put(self, "converged", bool(self.converged))
        put(self, "iterations", int(self.iterations))
        put(self, "wall_time", float(self.wall_time))
        n, nv = self.time.shape[0] if self.time.ndim else 0, len(self.joint_names)
        if self.n_intervals is None:
            put(self, "n_intervals", max(n - 1, 0))
        else:
            put(self, "n_intervals", int(self.n_intervals))
        if not self.muscle_names:
            for name, shape in (("muscle_force", (n, 0)), ("muscle_strength", (n, 0)),
                                ("muscle_length", (n, 0)), ("muscle_moment_arm", (n, 0, nv))):
                if getattr(self, name) is None:
                    put(self, name, np.zeros(shape))
        if not self.contact_names:
            for name in ("contact_force", "contact_moment", "contact_cop"):
                if getattr(self, name) is None:
                    put(self, name, np.zeros((n, 0, 3)))

    # ----------------------------------------------------------------- sizes and look-ups
    @property
    def n_nodes(self) -> int:
        """Number of nodes N."""
        return int(self.time.shape[0])

    @property
    def nq(self) -> int:
        """Configuration dimension."""
        return int(self.q.shape[1])

    @property
    def nv(self) -> int:
        """Velocity dimension (number of joint coordinates)."""
        return len(self.joint_names)

    @property
    def n_muscles(self) -> int:
        return len(self.muscle_names)

    @property
    def n_contacts(self) -> int:
        return len(self.contact_names)

    @property
    def final_time(self) -> float:
        """t[-1] in s."""
        return float(self.time[-1])

    @property
    def tau_total(self) -> np.ndarray:
        """tau_muscle + tau_contact + tau_reserve, (N, nv): equals rnea(q, v, a) node by node."""
        return self.tau_muscle + self.tau_contact + self.tau_reserve

    @property
    def config_units(self) -> list[str]:
        """Unit of each q column: q_units if given, else joint_units."""
        return list(self.q_units) if self.q_units is not None else list(self.joint_units)

    @property
    def velocity_units(self) -> list[str]:
        """Unit of each v column (rad/s or m/s)."""
        return [_V_UNIT[u] for u in self.joint_units]

    @property
    def acceleration_units(self) -> list[str]:
        """Unit of each a column."""
        return [_A_UNIT[u] for u in self.joint_units]

    @property
    def generalized_force_units(self) -> list[str]:
        """Unit of each tau column (N m for revolute, N for prismatic)."""
        return [_TAU_UNIT[u] for u in self.joint_units]

    @property
    def moment_arm_units(self) -> list[str]:
        """Unit of muscle_moment_arm along its last axis (m per rad = m, or m per m = 1)."""
        return [_MOMENT_ARM_UNIT[u] for u in self.joint_units]

    def joint(self, name: str) -> int:
        """Column index of joint coordinate `name` in v, a, tau_* and the moment arms' last axis
        (and in q when nq == nv)."""
        return _index(self.joint_names, name, "joint")

    def muscle(self, name: str) -> int:
        """Column index of muscle `name` in the muscle arrays."""
        return _index(self.muscle_names, name, "muscle")

    def contact(self, name: str) -> int:
        """Index of contact `name` along the second axis of the contact arrays."""
        return _index(self.contact_names, name, "contact")

    # ----------------------------------------------------------------- consistency
    def validate(self) -> "Result":
        """Check shapes, names and units for consistency; raise ValueError naming the field. Returns self."""
        if self.time.ndim != 1 or self.time.shape[0] < 1:
            raise ValueError(f"Result.time: expected shape (N,) with N >= 1, got {self.time.shape}")
        if not np.all(np.isfinite(self.time)):
            raise ValueError("Result.time: contains NaN or inf")
        if np.any(np.diff(self.time) < 0):
            raise ValueError("Result.time: node times must be non-decreasing")
        n = self.n_nodes
        nv = self.nv
        if nv < 1:
            raise ValueError("Result.joint_names: empty (need at least one joint coordinate)")
        _check_names("joint_names", self.joint_names)
        _check_names("muscle_names", self.muscle_names)
        _check_names("contact_names", self.contact_names)
        if len(self.joint_units) != nv:
            raise ValueError(f"Result.joint_units: {len(self.joint_units)} entries for {nv} joint_names")
        bad = [u for u in self.joint_units if u not in JOINT_UNITS]
        if bad:
            raise ValueError(f"Result.joint_units: unknown unit(s) {bad}, expected one of {JOINT_UNITS}")
        if self.q.ndim != 2 or self.q.shape[0] != n:
            raise ValueError(f"Result.q: expected shape (N={n}, nq), got {self.q.shape}")
        nq = self.q.shape[1]
        if self.q_units is None:
            if nq != nv:
                raise ValueError(f"Result.q_units: required when nq ({nq}) != nv ({nv})")
        elif len(self.q_units) != nq:
            raise ValueError(f"Result.q_units: {len(self.q_units)} entries for nq = {nq}")
        nm, nc = self.n_muscles, self.n_contacts
        expected = {
            "v": (n, nv), "a": (n, nv),
            "tau_muscle": (n, nv), "tau_contact": (n, nv), "tau_reserve": (n, nv),
            "com_position": (n, 3), "com_velocity": (n, 3), "gravity": (3,),
            "muscle_force": (n, nm), "muscle_strength": (n, nm), "muscle_length": (n, nm),
            "muscle_moment_arm": (n, nm, nv),
            "contact_force": (n, nc, 3), "contact_moment": (n, nc, 3), "contact_cop": (n, nc, 3),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if value is None:
                raise ValueError(f"Result.{name}: missing (required when its name list is not empty)")
            if value.shape != shape:
                raise ValueError(f"Result.{name}: expected shape {shape}, got {value.shape}")
        if set(self.summary_units) != set(self.summary):
            missing = sorted(set(self.summary) - set(self.summary_units))
            extra = sorted(set(self.summary_units) - set(self.summary))
            raise ValueError(f"Result.summary_units: must have the keys of summary "
                             f"(missing {missing}, extra {extra})")
        _check_names("reports", self.reports)
        self._validate_outputs()
        self._validate_parameters()
        if self.outer is not None:
            self.outer.validate()
        if self.objective_terms and math.isfinite(self.objective):
            total = math.fsum(self.objective_terms.values())
            if not math.isclose(total, self.objective, rel_tol=1e-6, abs_tol=1e-9):
                raise ValueError(f"Result.objective_terms: sum {total!r} != objective {self.objective!r}")
        if self.iterations < 0:
            raise ValueError(f"Result.iterations: negative ({self.iterations})")
        if self.n_intervals < 0:
            raise ValueError(f"Result.n_intervals: negative ({self.n_intervals})")
        return self

    def _validate_outputs(self) -> None:
        for name in ("output_units", "output_dims"):
            _check_same_keys(name, getattr(self, name), "outputs", self.outputs)
        for name in ("output_labels", "output_descriptions"):
            _check_subset(name, getattr(self, name), "outputs", self.outputs)
        n = self.n_nodes
        for key, value in self.outputs.items():
            if value.ndim < 1 or value.shape[0] != n:
                raise ValueError(f"Result.outputs: {key!r} has shape {value.shape}, "
                                 f"expected the node axis first (N={n}, ...)")
            dims = self.output_dims[key]
            if len(dims) != value.ndim:
                raise ValueError(f"Result.output_dims: {key!r} has {len(dims)} labels for {value.ndim} axes")
            if dims[0] != "node":
                raise ValueError(f"Result.output_dims: {key!r} must start with 'node', got {dims[0]!r}")
            if any(not d or any(c.isspace() for c in d) for d in dims):
                raise ValueError(f"Result.output_dims: {key!r} has an empty label or one with spaces: {dims}")
            labels = self.output_labels.get(key)
            if labels is None:
                continue
            if value.ndim < 2:
                raise ValueError(f"Result.output_labels: {key!r} has only the node axis (nothing to label)")
            if len(labels) != value.shape[-1]:
                raise ValueError(f"Result.output_labels: {key!r} has {len(labels)} labels for a last axis "
                                 f"of length {value.shape[-1]}")

    def _validate_parameters(self) -> None:
        for name in ("parameter_units", "parameter_free"):
            _check_same_keys(name, getattr(self, name), "parameters", self.parameters)
        _check_subset("parameter_descriptions", self.parameter_descriptions, "parameters", self.parameters)


@dataclass(frozen=True, eq=False, kw_only=True)
class OuterHistory:
    """What an outer loop did (``/outer`` in the file, docs/hdf5_schema.md). I iterations after the starting
    complex, k vertices, n design parameters, E evaluations (inner solves).

      method ("complex"), criterion (a name of iid_pin.nlp.criteria.CRITERIA), term (its goal, or "").
      parameter_names [n], lower (n,), upper (n,): the design parameters and their bounds.
      vertices (I+1, k, n), values (I+1, k), evaluations (I+1,): the complex after each iteration (0: the
      start) and the evaluations spent so far; value_spread, point_spread (I+1,): the stopping measures.
      points (E, n), point_values (E,) (NaN: the inner solve failed), point_status [E] (inner status),
      point_iterations (E,), point_wall_time (E,) s: every evaluation in order.
      value: the criterion at the best vertex; options {name: number}: k, alpha, tolerances, ...
    """

    method: str
    criterion: str
    term: str = ""
    parameter_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    vertices: np.ndarray
    values: np.ndarray
    evaluations: np.ndarray
    value_spread: np.ndarray
    point_spread: np.ndarray
    points: np.ndarray
    point_values: np.ndarray
    point_status: list[str]
    point_iterations: np.ndarray
    point_wall_time: np.ndarray
    value: float
    options: dict[str, float] = field(default_factory=dict)

    def __post_init__(self):
        put = object.__setattr__
        n = len(self.parameter_names)
        for name, shape in (("lower", (n,)), ("upper", (n,)), ("vertices", (-1, 0, n)), ("values", (-1, 0)),
                            ("evaluations", (-1,)), ("value_spread", (-1,)), ("point_spread", (-1,)),
                            ("points", (-1, n)), ("point_values", (-1,)), ("point_iterations", (-1,)),
                            ("point_wall_time", (-1,))):
            value = np.array(getattr(self, name), dtype=float)
            put(self, name, np.zeros(tuple(max(d, 0) for d in shape)) if value.size == 0 else value)
        for name in ("method", "criterion", "term"):
            put(self, name, str(getattr(self, name)))
        put(self, "parameter_names", [str(s) for s in self.parameter_names])
        put(self, "point_status", [str(s) for s in self.point_status])
        put(self, "value", float(self.value))
        put(self, "options", {str(k): float(v) for k, v in self.options.items()})

    def validate(self) -> None:
        """Check that the arrays agree in shape; ValueError naming the field."""
        n, iterations, evaluations = len(self.parameter_names), self.vertices.shape[0], self.points.shape[0]
        k = self.vertices.shape[1] if self.vertices.ndim == 3 else 0
        _check_names("outer.parameter_names", self.parameter_names)
        expected = {"lower": (n,), "upper": (n,), "vertices": (iterations, k, n), "values": (iterations, k),
                    "evaluations": (iterations,), "value_spread": (iterations,), "point_spread": (iterations,),
                    "points": (evaluations, n), "point_values": (evaluations,),
                    "point_iterations": (evaluations,), "point_wall_time": (evaluations,)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"Result.outer.{name}: expected shape {shape}, got {getattr(self, name).shape}")
        if len(self.point_status) != evaluations:
            raise ValueError(f"Result.outer.point_status: {len(self.point_status)} entries for {evaluations} points")


#: Names of the Result fields that hold numpy arrays.
ARRAY_FIELDS = ("time", "q", "v", "a", "muscle_force", "muscle_strength", "muscle_length", "muscle_moment_arm",
                 "contact_force", "contact_moment", "contact_cop", "tau_muscle", "tau_contact", "tau_reserve",
                 "com_position", "com_velocity", "gravity")


def _index(names: list[str], name: str, what: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"no {what} named {name!r}; known: {', '.join(names) or '(none)'}") from None


def _check_names(field_name: str, names: list[str]) -> None:
    if any(not s for s in names):
        raise ValueError(f"Result.{field_name}: empty name")
    if len(set(names)) != len(names):
        dup = sorted({s for s in names if names.count(s) > 1})
        raise ValueError(f"Result.{field_name}: duplicate name(s) {dup}")


def _check_same_keys(field_name: str, values: dict, of_name: str, of: dict) -> None:
    if set(values) != set(of):
        missing, extra = sorted(set(of) - set(values)), sorted(set(values) - set(of))
        raise ValueError(f"Result.{field_name}: must have the keys of {of_name} "
                         f"(missing {missing}, extra {extra})")


def _check_subset(field_name: str, values: dict, of_name: str, of: dict) -> None:
    extra = sorted(set(values) - set(of))
    if extra:
        raise ValueError(f"Result.{field_name}: key(s) {extra} not in {of_name}")


def units_from_model(model) -> tuple[list[str], list[str] | None]:
    """Units of a pin.Model's coordinates: (joint_units per velocity coordinate, q_units or None if nq == nv).

    Revolute -> "rad", prismatic -> "m"; quaternion / (cos, sin) configuration entries -> "1".
    Raises ValueError for joint types it does not know.
    """
    v_units: list[str] = []
    q_units: list[str] = []
    for joint in list(model.joints)[1:]:
        kind = joint.shortname()
        if kind.startswith("JointModelMimic"):
            continue  # nq = nv = 0
        if kind.startswith(("JointModelR", "JointModelH")):
            unbounded = kind.startswith("JointModelRUB") or kind.startswith("JointModelRevoluteUnbounded")
            v_units += ["rad"]
            q_units += ["1", "1"] if unbounded else ["rad"]
        elif kind.startswith("JointModelP"):
            if kind == "JointModelPlanar":
                v_units += ["m", "m", "rad"]
                q_units += ["m", "m", "1", "1"]
            else:
                v_units += ["m"]
                q_units += ["m"]
        elif kind == "JointModelFreeFlyer":
            v_units += ["m"] * 3 + ["rad"] * 3
            q_units += ["m"] * 3 + ["1"] * 4
        elif kind == "JointModelSpherical":
            v_units += ["rad"] * 3
            q_units += ["1"] * 4
        elif kind == "JointModelSphericalZYX":
            v_units += ["rad"] * 3
            q_units += ["rad"] * 3
        elif kind == "JointModelTranslation":
            v_units += ["m"] * 3
            q_units += ["m"] * 3
        elif kind == "JointModelUniversal":
            v_units += ["rad"] * 2
            q_units += ["rad"] * 2
        else:
            raise ValueError(f"units_from_model: unsupported joint type {kind}")
    if len(v_units) != model.nv or len(q_units) != model.nq:
        raise ValueError("units_from_model: joint dimensions do not add up to the model's nq/nv")
    return v_units, (None if q_units == v_units else q_units)


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (for Result.model_sha256)."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def muscle_ratio(result: Result) -> np.ndarray:
    """f/N (N, nm): muscle force over its strength bound at each node; NaN where the strength is 0."""
    strength = result.muscle_strength
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(strength > 0, result.muscle_force / np.where(strength > 0, strength, 1.0), np.nan)
