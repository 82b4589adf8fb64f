"""The result of one solve: plain numpy data with units, shared by solvers, writers, plots and validation.

A Result is a few nested records, grouped by how they are read: ``motion`` (time, coordinates, centre of
mass), ``forces`` (generalized forces by source, ``muscles``, ``contacts``), ``outputs`` and ``parameters``
(problem-declared), ``solve`` (solver, status, objective), ``summary`` (headline numbers), ``provenance``
(problem, model, subject, sweep case) and ``outer`` (an outer loop's history).

Shapes use N = number of nodes, nq / nv = configuration / velocity dimension, nm = muscles, nc = contacts.
All arrays are float64, SI units, world frame (x forward, y left, z up).
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field

import numpy as np

#: Allowed units of one velocity coordinate (``Motion.joint_units``).
JOINT_UNITS = ("rad", "m")

# Derived per-column units, keyed by the coordinate's unit.
_V_UNIT = {"rad": "rad/s", "m": "m/s"}
_A_UNIT = {"rad": "rad/s^2", "m": "m/s^2"}
_TAU_UNIT = {"rad": "N m", "m": "N"}
_MOMENT_ARM_UNIT = {"rad": "m", "m": "1"}  # r = -dL/dq: m/rad (= m) for revolute, m/m for prismatic

_record = dataclass(frozen=True, eq=False, kw_only=True)


def _put(record, name: str, value) -> None:
    object.__setattr__(record, name, value)


def _floats(record, *names: str) -> None:
    for name in names:
        value = getattr(record, name)
        if value is not None:
            _put(record, name, np.array(value, dtype=float))


@_record
class Motion:
    """Kinematics node by node.

      time (N,) s: node times, t[0] = 0, t[-1] = final time (take-off for jumps).
      joint_names [nv]: the model's velocity coordinates (Pinocchio joint names, 1-dof each for our models).
      joint_units [nv]: "rad" (revolute) or "m" (prismatic) per velocity coordinate; see `units_from_model`.
      q (N, nq), v (N, nv) rad/s|m/s, a (N, nv) rad/s^2|m/s^2.
      q_units [nq] or None: only when nq != nv (free flyer, unbounded revolute); None means = joint_units.
      com_position (N, 3) m, com_velocity (N, 3) m/s.
    """

    time: np.ndarray
    joint_names: list[str]
    joint_units: list[str]
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    com_position: np.ndarray
    com_velocity: np.ndarray
    q_units: list[str] | None = None

    def __post_init__(self):
        _floats(self, *MOTION_ARRAYS)
        _put(self, "joint_names", [str(s) for s in self.joint_names])
        _put(self, "joint_units", [str(s) for s in self.joint_units])
        if self.q_units is not None:
            _put(self, "q_units", [str(s) for s in self.q_units])

    @property
    def n_nodes(self) -> int:
        """Number of nodes N."""
        return int(self.time.shape[0]) if self.time.ndim else 0

    @property
    def nq(self) -> int:
        """Configuration dimension."""
        return int(self.q.shape[1])

    @property
    def nv(self) -> int:
        """Velocity dimension (number of joint coordinates)."""
        return len(self.joint_names)

    @property
    def final_time(self) -> float:
        """t[-1] in s."""
        return float(self.time[-1])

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
        """Unit of the muscle moment arms along their last axis (m per rad = m, or m per m = 1)."""
        return [_MOMENT_ARM_UNIT[u] for u in self.joint_units]

    def joint(self, name: str) -> int:
        """Column index of joint coordinate `name` in v, a, tau_* and the moment arms' last axis
        (and in q when nq == nv)."""
        return _index(self.joint_names, name, "joint")

    def validate(self) -> None:
        if self.time.ndim != 1 or self.time.shape[0] < 1:
            raise ValueError(f"Result.time: expected shape (N,) with N >= 1, got {self.time.shape}")
        if not np.all(np.isfinite(self.time)):
            raise ValueError("Result.time: contains NaN or inf")
        if np.any(np.diff(self.time) < 0):
            raise ValueError("Result.time: node times must be non-decreasing")
        n, nv = self.n_nodes, self.nv
        if nv < 1:
            raise ValueError("Result.joint_names: empty (need at least one joint coordinate)")
        _check_names("joint_names", self.joint_names)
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
        _check_shapes(self, {"v": (n, nv), "a": (n, nv), "com_position": (n, 3), "com_velocity": (n, 3)})


@_record
class Muscles:
    """Muscle arrays: names [nm]; force, strength (the bound N_i), length: (N, nm) N, N, m; moment_arm
    (N, nm, nv) m (m/m for prismatic coordinates): r = -dL/dq, tau_muscle = sum_i r_i f_i. The arrays may be
    omitted (None) when there are no muscles."""

    names: list[str] = field(default_factory=list)
    force: np.ndarray | None = None
    strength: np.ndarray | None = None
    length: np.ndarray | None = None
    moment_arm: np.ndarray | None = None

    def __post_init__(self):
        _floats(self, *MUSCLE_ARRAYS)
        _put(self, "names", [str(s) for s in self.names])

    @property
    def count(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Column index of muscle `name` in the muscle arrays."""
        return _index(self.names, name, "muscle")

    def ratio(self) -> np.ndarray:
        """f/N (N, nm): force over its strength bound at each node; NaN where the strength is 0."""
        strength = self.strength
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(strength > 0, self.force / np.where(strength > 0, strength, 1.0), np.nan)


@_record
class Contacts:
    """Contact arrays: names [nc]; force (N, nc, 3) N, moment (N, nc, 3) N m about the contact frame origin,
    cop (N, nc, 3) m (NaN where the normal force is ~0); all in world coordinates. The arrays may be omitted
    (None) when there are no contacts."""

    names: list[str] = field(default_factory=list)
    force: np.ndarray | None = None
    moment: np.ndarray | None = None
    cop: np.ndarray | None = None

    def __post_init__(self):
        _floats(self, *CONTACT_ARRAYS)
        _put(self, "names", [str(s) for s in self.names])

    @property
    def count(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of contact `name` along the second axis of the contact arrays."""
        return _index(self.names, name, "contact")


@_record
class Forces:
    """Forces node by node: tau_muscle, tau_contact, tau_reserve (N, nv) N m|N, the generalized forces by
    source (rnea(q, v, a) = their sum); the muscles' and contacts' own arrays. Omitted muscle / contact
    arrays are filled with empty ones when their name list is empty."""

    tau_muscle: np.ndarray
    tau_contact: np.ndarray
    tau_reserve: np.ndarray
    muscles: Muscles = field(default_factory=Muscles)
    contacts: Contacts = field(default_factory=Contacts)

    def __post_init__(self):
        _floats(self, *FORCE_ARRAYS)
        n, nv = self.tau_muscle.shape if self.tau_muscle.ndim == 2 else (0, 0)
        if not self.muscles.names:
            _fill(self.muscles, {"force": (n, 0), "strength": (n, 0), "length": (n, 0), "moment_arm": (n, 0, nv)})
        if not self.contacts.names:
            _fill(self.contacts, {"force": (n, 0, 3), "moment": (n, 0, 3), "cop": (n, 0, 3)})

    @property
    def tau_total(self) -> np.ndarray:
        """tau_muscle + tau_contact + tau_reserve, (N, nv): equals rnea(q, v, a) node by node."""
        return self.tau_muscle + self.tau_contact + self.tau_reserve

    def validate(self, n: int, nv: int) -> None:
        _check_names("muscle_names", self.muscles.names)
        _check_names("contact_names", self.contacts.names)
        nm, nc = self.muscles.count, self.contacts.count
        _check_shapes(self, {"tau_muscle": (n, nv), "tau_contact": (n, nv), "tau_reserve": (n, nv)})
        _check_shapes(self.muscles, {"force": (n, nm), "strength": (n, nm), "length": (n, nm),
                                     "moment_arm": (n, nm, nv)}, "muscle_")
        _check_shapes(self.contacts, {"force": (n, nc, 3), "moment": (n, nc, 3), "cop": (n, nc, 3)}, "contact_")


@_record
class Outputs:
    """Problem-declared outputs (keys become HDF5 names), each keyed by name: values {name: array} whose
    first axis is the node axis (N, ...), e.g. pedal_force_left (N, 3); units {name: unit} and dims {name:
    one label per axis, the first "node"} for every output; labels {name: names along the last axis}
    optional (outputs of 2+ axes only); descriptions {name: text} (missing ones become "")."""

    values: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    dims: dict[str, list[str]] = field(default_factory=dict)
    labels: dict[str, list[str]] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        _put(self, "values", {str(k): np.array(x, dtype=float) for k, x in self.values.items()})
        _put(self, "units", {str(k): str(u) for k, u in self.units.items()})
        _put(self, "dims", {str(k): [str(s) for s in x] for k, x in self.dims.items()})
        _put(self, "labels", {str(k): [str(s) for s in x] for k, x in self.labels.items()})
        given = {str(k): str(text) for k, text in self.descriptions.items()}
        _put(self, "descriptions", {k: "" for k in self.values} | given)

    def validate(self, n: int) -> None:
        for name in ("units", "dims"):
            _check_same_keys(f"output_{name}", getattr(self, name), "outputs", self.values)
        for name in ("labels", "descriptions"):
            _check_subset(f"output_{name}", getattr(self, name), "outputs", self.values)
        for key, value in self.values.items():
            if value.ndim < 1 or value.shape[0] != n:
                raise ValueError(f"Result.outputs: {key!r} has shape {value.shape}, "
                                 f"expected the node axis first (N={n}, ...)")
            dims = self.dims[key]
            if len(dims) != value.ndim:
                raise ValueError(f"Result.output_dims: {key!r} has {len(dims)} labels for {value.ndim} axes")
            if dims[0] != "node":
                raise ValueError(f"Result.output_dims: {key!r} must start with 'node', got {dims[0]!r}")
            if any(not d or any(c.isspace() for c in d) for d in dims):
                raise ValueError(f"Result.output_dims: {key!r} has an empty label or one with spaces: {dims}")
            labels = self.labels.get(key)
            if labels is None:
                continue
            if value.ndim < 2:
                raise ValueError(f"Result.output_labels: {key!r} has only the node axis (nothing to label)")
            if len(labels) != value.shape[-1]:
                raise ValueError(f"Result.output_labels: {key!r} has {len(labels)} labels for a last axis "
                                 f"of length {value.shape[-1]}")


@_record
class Parameters:
    """Problem parameters, each keyed by name: values {name: value used in the solve} with units and free
    (True = optimized design variable, False = fixed) for every parameter; descriptions (missing ones "")."""

    values: dict[str, float] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    free: dict[str, bool] = field(default_factory=dict)
    descriptions: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        _put(self, "values", {str(k): float(x) for k, x in self.values.items()})
        _put(self, "units", {str(k): str(u) for k, u in self.units.items()})
        _put(self, "free", {str(k): bool(x) for k, x in self.free.items()})
        given = {str(k): str(text) for k, text in self.descriptions.items()}
        _put(self, "descriptions", {k: "" for k in self.values} | given)

    def validate(self) -> None:
        for name in ("units", "free"):
            _check_same_keys(f"parameter_{name}", getattr(self, name), "parameters", self.values)
        _check_subset("parameter_descriptions", self.descriptions, "parameters", self.values)


@_record
class Solve:
    """How the solve went: solver ("ipopt", "complex", ...), status, converged, iterations, wall_time s,
    transcription, n_intervals (None: N - 1); midpoint_acceleration: Hermite–Simpson's midpoint scheme as
    solved ("free" or "linear"; "" otherwise); objective, objective_terms {name: weighted value} summing to
    it; constraint_violations {constraint name: worst violation} (in the constraint's own units)."""

    objective: float
    objective_terms: dict[str, float] = field(default_factory=dict)
    constraint_violations: dict[str, float] = field(default_factory=dict)
    solver: str = ""
    status: str = ""
    converged: bool = False
    iterations: int = 0
    wall_time: float = math.nan
    transcription: str = ""
    midpoint_acceleration: str = ""
    n_intervals: int | None = None

    def __post_init__(self):
        for name in ("objective_terms", "constraint_violations"):
            _put(self, name, {str(k): float(val) for k, val in getattr(self, name).items()})
        for name in ("solver", "status", "transcription", "midpoint_acceleration"):
            _put(self, name, str(getattr(self, name)))
        _put(self, "objective", float(self.objective))
        _put(self, "converged", bool(self.converged))
        _put(self, "iterations", int(self.iterations))
        _put(self, "wall_time", float(self.wall_time))
        if self.n_intervals is not None:
            _put(self, "n_intervals", int(self.n_intervals))

    def validate(self) -> None:
        if self.objective_terms and math.isfinite(self.objective):
            total = math.fsum(self.objective_terms.values())
            if not math.isclose(total, self.objective, rel_tol=1e-6, abs_tol=1e-9):
                raise ValueError(f"Result.objective_terms: sum {total!r} != objective {self.objective!r}")
        if self.iterations < 0:
            raise ValueError(f"Result.iterations: negative ({self.iterations})")
        if self.n_intervals < 0:
            raise ValueError(f"Result.n_intervals: negative ({self.n_intervals})")


@_record
class Summary:
    """Headline numbers: values {name: value} with units {name: unit} for the same keys ("1" if
    dimensionless)."""

    values: dict[str, float] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        _put(self, "values", {str(k): float(v) for k, v in self.values.items()})
        _put(self, "units", {str(k): str(u) for k, u in self.units.items()})

    def validate(self) -> None:
        if set(self.units) != set(self.values):
            missing = sorted(set(self.values) - set(self.units))
            extra = sorted(set(self.units) - set(self.values))
            raise ValueError(f"Result.summary_units: must have the keys of summary "
                             f"(missing {missing}, extra {extra})")


@_record
class Provenance:
    """Where the result came from: problem_text, problem_path; reports (names of the summary reports the
    problem selected, e.g. ["jump"]); model_path, model_sha256 (the URDF, muscles inside it, see
    `file_sha256`); subject {"height": m, "mass": kg} used for scaling ({} if none); gravity (3,) m/s^2;
    notes (free text); case {"study", "case", "condition", "criterion", "problem_sha256": text}: which case
    of which study (``iid-pin sweep``) the result is, {} for a single solve."""

    problem_text: str = ""
    problem_path: str = ""
    reports: list[str] = field(default_factory=list)
    model_path: str = ""
    model_sha256: str = ""
    subject: dict[str, float] = field(default_factory=dict)
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    notes: str = ""
    case: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        for name in ("problem_text", "problem_path", "model_path", "model_sha256", "notes"):
            _put(self, name, str(getattr(self, name)))
        _put(self, "reports", [str(s) for s in self.reports])
        _put(self, "subject", {str(k): float(v) for k, v in self.subject.items()})
        _put(self, "gravity", np.array(self.gravity, dtype=float))
        _put(self, "case", {str(k): str(v) for k, v in self.case.items()})

    def validate(self) -> None:
        _check_names("reports", self.reports)
        _check_shapes(self, {"gravity": (3,)})


@_record
class Result:
    """Everything one solve produced, node by node (see docs/hdf5_schema.md for the file layout), as nested
    records: motion (`Motion`), forces (`Forces`: generalized forces, muscles, contacts), outputs
    (`Outputs`) and parameters (`Parameters`) the problem declared, solve (`Solve`: solver, status,
    objective), summary (`Summary`), provenance (`Provenance`: problem, model, subject, sweep case) and
    outer: an OuterHistory (solver "complex": vertices and values of every iteration, every evaluation; the
    rest of the Result is then the inner solution at the best vertex) or None.

    Every record is frozen: build a changed copy with ``dataclasses.replace`` (nested:
    ``replace(r, solve=replace(r.solve, iterations=3))``). Call `validate()` to check shapes (writers do).
    """

    motion: Motion
    forces: Forces
    solve: Solve
    outputs: Outputs = field(default_factory=Outputs)
    parameters: Parameters = field(default_factory=Parameters)
    summary: Summary = field(default_factory=Summary)
    provenance: Provenance = field(default_factory=Provenance)
    outer: OuterHistory | None = None

    def __post_init__(self):
        if self.solve.n_intervals is None:
            _put(self.solve, "n_intervals", max(self.motion.n_nodes - 1, 0))

    @property
    def converged(self) -> bool:
        """solve.converged (read in very many places)."""
        return self.solve.converged

    @property
    def status(self) -> str:
        """solve.status (read in very many places)."""
        return self.solve.status

    @property
    def n_nodes(self) -> int:
        """motion.n_nodes: the number of nodes N."""
        return self.motion.n_nodes

    def validate(self) -> "Result":
        """Check shapes, names and units for consistency; raise ValueError naming the field. Returns self."""
        self.motion.validate()
        self.forces.validate(self.motion.n_nodes, self.motion.nv)
        self.summary.validate()
        self.provenance.validate()
        self.outputs.validate(self.motion.n_nodes)
        self.parameters.validate()
        if self.outer is not None:
            self.outer.validate()
        self.solve.validate()
        return self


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


#: Names of the fields that hold numpy arrays, by record.
MOTION_ARRAYS = ("time", "q", "v", "a", "com_position", "com_velocity")
FORCE_ARRAYS = ("tau_muscle", "tau_contact", "tau_reserve")
MUSCLE_ARRAYS = ("force", "strength", "length", "moment_arm")
CONTACT_ARRAYS = ("force", "moment", "cop")


def _fill(record, shapes: dict) -> None:
    """Empty arrays for the omitted (None) fields of a muscle / contact record without names."""
    for name, shape in shapes.items():
        if getattr(record, name) is None:
            _put(record, name, np.zeros(shape))


def _check_shapes(record, expected: dict, prefix: str = "") -> None:
    for name, shape in expected.items():
        value = getattr(record, name)
        if value is None:
            raise ValueError(f"Result.{prefix}{name}: missing (required when its name list is not empty)")
        if value.shape != shape:
            raise ValueError(f"Result.{prefix}{name}: expected shape {shape}, got {value.shape}")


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
    """Hex SHA-256 of a file's bytes (for Provenance.model_sha256)."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def muscle_ratio(result: Result) -> np.ndarray:
    """f/N (N, nm): muscle force over its strength bound at each node; NaN where the strength is 0."""
    return result.forces.muscles.ratio()
