"""How every coordinate moves in the NLP: collocated rows from the transcription, fixed values, and the explicit
motions (prescribed, Fourier, polynomial, B-spline, dependent, solved for by a combination) as (q, v, a) rows."""

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from iid_pin.goals.context import ConstraintBlock
from iid_pin.problem.coordinates import EXPLICIT, bspline_motion, explicit_motion, spline_rows
from iid_pin.problem.dependent import DependentMotion, check_partition, dependent_motion
from iid_pin.problem.layout import block
from iid_pin.problem.spline_design import check_bounds, control_names
from iid_pin.transcription.base import JointBounds


@dataclass(frozen=True)
class Posture:
    """``[initial]`` and ``[final_guess]``: joint -> value, and the joints free at the start."""

    start: dict
    free: list
    end: dict


@dataclass(frozen=True)
class Dependent:
    """Dependent coordinates: their indices, the position-level loops that close them, limits and variables."""

    joints: list
    loops: list
    limits: np.ndarray           # (n, 2)
    motion: DependentMotion


@dataclass
class Motions:
    """How every coordinate moves: (q, v, a) rows and what the explicit ones add to the NLP."""

    explicit: dict               # coordinate index -> (q, v, a) rows of a non-collocated coordinate
    named: dict                  # coordinate name -> motion of a prescribed, Fourier or polynomial coordinate
    fourier_q: dict              # coordinate index -> q row (Fourier, polynomial) to keep within the joint limits
    splines: list = field(default_factory=list)   # Blocks of the B-spline control points
    holds: list = field(default_factory=list)     # ConstraintBlocks: B-splines held at the initial posture
    dependent: Dependent | None = None
    optimized: list = field(default_factory=list)  # indices of the coordinates with decision variables
    Q: ca.MX = None
    V: ca.MX = None
    A: ca.MX = None


def coordinate_motions(coordinates: list, joints, model, element_bounds: dict, posture: Posture, bounds: JointBounds,
             traj, T: ca.MX, param_symbols: dict, elements: list, guess, path) -> Motions:
    """Every coordinate's (q, v, a) rows: collocated, fixed, or moved explicitly by its parameterization."""
    names = joints.names
    named = {c.name: explicit_motion(c, traj.tau, T, param_symbols, path)
             for c in coordinates if c.parameterization in EXPLICIT}
    explicit = {names.index(n): m for n, m in named.items() if n in names}
    fourier_q = {names.index(c.name): named[c.name][0] for c in coordinates
                 if c.parameterization in ("fourier", "polynomial") and c.name in names}
    motions = Motions(explicit, named, fourier_q)
    _bspline_motions(motions, coordinates, names, model, element_bounds, posture, traj.tau, T, param_symbols, guess,
                     path)
    motions.dependent = _dependent(coordinates, elements, names, model, bounds, posture, traj, guess, path)
    dependent_joints = [] if motions.dependent is None else motions.dependent.joints
    if motions.dependent is not None:
        explicit.update(motions.dependent.motion.rows)
    motions.optimized = sorted(joints.free + dependent_joints
                               + [names.index(c.name) for c in coordinates if c.parameterization == "bspline"])
    for c in coordinates:       # in file order: a combination may use a joint solved for above it
        if c.solve_for:
            j = names.index(c.solve_for)
            explicit[j] = _solved_joint(c, named[c.name], *_matrices(traj, joints, explicit), names)
            if c.parameterization in ("fourier", "polynomial"):
                fourier_q[j] = explicit[j][0]
    motions.Q, motions.V, motions.A = _matrices(traj, joints, explicit)
    return motions


def _bspline_motions(motions: Motions, coordinates: list, names: list, model, element_bounds: dict,
                     posture: Posture, tau, T, param_symbols: dict, guess, path) -> None:
    """B-spline coordinates into ``motions``: a designed one from its control-point parameters, the others from
    control points of their own (a block each, held at the initial posture unless free there)."""
    for c in coordinates:
        if c.parameterization != "bspline":
            continue
        i = names.index(c.name)
        if c.design:
            check_bounds(c, *joint_limits(model, i), element_bounds.get(c.name, (None, None))[0], path)
            motions.explicit[i] = spline_rows(c, tau, T, ca.horzcat(*[param_symbols[n] for n in control_names(c)]))
            continue
        lo, hi = _element_limits(*joint_limits(model, i), element_bounds.get(c.name))
        start = posture.start.get(c.name, 0.0)
        previous = guess.at(guess.q[i], tau) if guess is not None else None
        sym_c, c_lo, c_hi, c_guess, rows = bspline_motion(c, tau, T, lo, hi, start, posture.end.get(c.name, start),
                                                           previous)
        motions.explicit[i] = rows
        motions.splines.append(block("spline", c.name, sym_c, c_lo, c_hi, c_guess))
        if c.name in posture.start and c.name not in posture.free:
            motions.holds.append(ConstraintBlock.equal(f"initial {c.name}", sym_c[0] - start, [f"initial {c.name}"]))


def _dependent(coordinates: list, elements: list, names: list, model, bounds: JointBounds, posture: Posture, traj,
               guess, path) -> Dependent | None:
    """The dependent coordinates' variables (None without any), after checking that the position-level loops
    determine them."""
    joints = [names.index(c.name) for c in coordinates if c.parameterization == "dependent"]
    loops = [e for e in elements if e.kind == "loop" and getattr(e, "level", "") == "position"]
    check_partition(joints, loops, names, path)
    if not joints:
        return None
    limits = np.array([joint_limits(model, j) for j in joints])
    previous = None if guess is None else tuple(guess.at(x[joints], traj.tau) for x in (guess.q, guess.v, guess.a))
    motion = dependent_motion(joints, traj.n_points, limits[:, 0], limits[:, 1],
                              [posture.start[names[j]] for j in joints], bounds.v_max, bounds.a_max, previous)
    return Dependent(joints, loops, limits, motion)


def _matrices(traj, joints, explicit: dict) -> tuple:
    """(Q, V, A), each (n, K): collocated rows from the transcription, explicit rows, fixed values."""
    K, zeros = traj.n_points, np.zeros(len(joints.names))
    return tuple(_full_matrix(level, joints.free, fixed, K, {i: m[k] for i, m in explicit.items()})
                 for k, (level, fixed) in enumerate(((traj.q, joints.fixed_values), (traj.v, zeros), (traj.a, zeros))))


def _full_matrix(rows_free: ca.MX, free: list, fixed_values: np.ndarray, K: int, explicit: dict) -> ca.MX:
    """Stack free rows (decision expressions), explicit rows (functions of time and parameters) and fixed
    rows (constants) into an (n, K) matrix."""
    rows = []
    it = iter(range(rows_free.shape[0]))
    for i in range(len(fixed_values)):
        if i in free:
            rows.append(rows_free[next(it), :])
        elif i in explicit:
            rows.append(explicit[i])
        else:
            rows.append(ca.MX(ca.DM(np.full((1, K), fixed_values[i]))))
    return ca.vertcat(*rows)


def _solved_joint(c, motion, Q, V, A, names):
    """(q, v, a) rows of the joint that makes combination ``c`` follow ``motion`` exactly:
    q_j = (m − Σ_{k≠j} w_k q_k) / w_j (and the same for v and a)."""
    rows = []
    for level, M in zip(motion, (Q, V, A)):
        rest = level
        for joint, weight in c.combination.items():
            if joint != c.solve_for:
                rest = rest - weight * M[names.index(joint), :]
        rows.append(rest / c.combination[c.solve_for])
    return tuple(rows)


def _element_limits(lo: float, hi: float, bound) -> tuple[float, float]:
    """Joint limits narrowed by a force element's (lower, upper), either None (e.g. a joint an element lets
    move one way only)."""
    if bound is None:
        return lo, hi
    return (lo if bound[0] is None else max(lo, bound[0])), (hi if bound[1] is None else min(hi, bound[1]))


def joint_limits(model, i) -> tuple[float, float]:
    """Finite joint limits of coordinate i (±10 where the URDF gives none)."""
    lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
    return (float(lo) if np.isfinite(lo) and lo > -1e10 else -10.0, float(hi) if np.isfinite(hi) and hi < 1e10 else 10.0)

