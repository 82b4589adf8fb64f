"""Named CasADi Functions of one human model, built once and mapped over the constraint points."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.model.muscles import path_length, strength


@dataclass
class ModelFunctions:
    """Per-point functions of (q, v, a, …); call ``.map(K)`` on them to evaluate all points at once."""

    muscle_geometry: ca.Function      # (q, v) -> (length nm, moment_arm nm×nv, lengthening velocity nm)
    muscle_strength: ca.Function      # (length, lengthening velocity) -> N_i (nm)
    muscle_generalized: ca.Function   # (q, f) -> Σ r_i f_i (nv)
    inverse_dynamics: ca.Function     # (q, v, a) -> rnea (nv)
    contact_generalized: dict         # contact name -> Function (q, force 3, moment 3) -> J^T w (nv)
    com: ca.Function                  # (q, v) -> (position 3, velocity 3)
    contact_origin: dict              # contact name -> Function q -> frame origin (3), world
    contact_frames: dict              # contact name -> frame name


def build_model_functions(sym, muscles, contact_frames: dict, strength_model: str) -> ModelFunctions:
    """Build every per-point Function of the model once (SX, expanded)."""
    nq, nv = sym.nq, sym.nv
    q = ca.SX.sym("q", nq)
    v = ca.SX.sym("v", nv)
    a = ca.SX.sym("a", nv)

    poses = {}

    def link_pose(link):
        # each link's forward kinematics once, shared by every muscle path point on it
        if link not in poses:
            poses[link] = sym.frame_pose(q, link)
        return poses[link]

    if muscles:
        lengths = ca.vertcat(*[path_length(m, link_pose) for m in muscles])
        dl_dq = ca.jacobian(lengths, q)
        lengthening = ca.mtimes(dl_dq, v)
        moment_arms = -dl_dq
    else:
        lengths = ca.SX(0, 1)
        moment_arms = ca.SX(0, nv)
        lengthening = ca.SX(0, 1)
    geometry = ca.Function("muscle_geometry", [q, v], [lengths, moment_arms, lengthening],
                           ["q", "v"], ["length", "moment_arm", "lengthening_velocity"])
    l_mt = ca.SX.sym("length", len(muscles))
    v_mt = ca.SX.sym("lengthening_velocity", len(muscles))
    if strength_model == "constant" or not muscles:
        bound = ca.SX(ca.DM([m.max_isometric_force for m in muscles]))
    else:
        bound = ca.vertcat(*[strength(m, l_mt[i], v_mt[i]) for i, m in enumerate(muscles)])
    strength_fn = ca.Function("muscle_strength", [l_mt, v_mt], [bound], ["length", "lengthening_velocity"],
                              ["strength"])
    f = ca.SX.sym("f", len(muscles))
    generalized = ca.Function("muscle_generalized", [q, f], [ca.mtimes(moment_arms.T, f)], ["q", "f"], ["tau"])
    rnea = ca.Function("inverse_dynamics", [q, v, a], [sym.rnea(q, v, a)], ["q", "v", "a"], ["tau"])

    force = ca.SX.sym("force", 3)
    moment = ca.SX.sym("moment", 3)
    contact_fns, origins = {}, {}
    for name, frame in contact_frames.items():
        jac = sym.frame_jacobian(q, frame)
        tau_c = ca.mtimes(jac.T, ca.vertcat(force, moment))
        contact_fns[name] = ca.Function(f"contact_{name}", [q, force, moment], [tau_c],
                                        ["q", "force", "moment"], ["tau"])
        origins[name] = ca.Function(f"origin_{name}", [q], [sym.frame_position(q, frame)], ["q"], ["position"])
    com = ca.Function("com", [q, v], [sym.com(q), sym.com_velocity(q, v)], ["q", "v"],
                      ["position", "velocity"])
    return ModelFunctions(geometry, strength_fn, generalized, rnea, contact_fns, com, origins, dict(contact_frames))


def build_point_function(fns: ModelFunctions, muscles, contacts, body_weight: float, strength_model: str,
                         nq: int, nv: int, point_options: dict | None = None) -> ca.Function:
    """The physics at one constraint point, as one named SX Function to ``map`` over all points.

    Inputs: q, v, a, f_norm (f_i/F_i), contact (per contact [F_x, F_z] / BW and M_y / (BW·m)),
    tau_reserve (N m). Outputs: the inverse-dynamics residual / (BW·1 m), the strength margin
    (f_i − N_i)/F_i, friction and centre-of-pressure margins (≤ 0 when satisfied), COM position and
    velocity, and the activation f_i/N_i. ``contacts`` is a list of ContactPoints-like objects (name,
    heel/toe offsets, friction).
    """
    q, v, a = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv)
    nm, nc = len(muscles), len(contacts)
    f_norm = ca.SX.sym("f_norm", nm)
    w = ca.SX.sym("contact", 3 * nc)
    tau_res = ca.SX.sym("tau_reserve", nv)
    max_force = ca.DM([m.max_isometric_force for m in muscles]) if nm else ca.DM(0, 1)
    force = f_norm * max_force
    residual = fns.inverse_dynamics(q, v, a) - tau_res
    lengths, arms, lengthening = fns.muscle_geometry(q, v)
    if nm:
        residual -= ca.mtimes(arms.T, force)
    friction, cop = [], []
    for i, c in enumerate(contacts):
        fx, fz, my = w[3 * i] * body_weight, w[3 * i + 1] * body_weight, w[3 * i + 2] * body_weight
        residual -= fns.contact_generalized[c.name](q, ca.vertcat(fx, 0, fz), ca.vertcat(0, my, 0))
        friction += [fx - c.friction * fz, -fx - c.friction * fz]
        # COP offset d = -M_y/F_z must lie in [heel, toe]: written without dividing by F_z.
        cop += [c.heel_offset * fz + my, -my - c.toe_offset * fz]
    if nm and strength_model != "constant":
        n_max = fns.muscle_strength(lengths, lengthening)
        margin = (force - n_max) / max_force
        activation = force / n_max
    else:
        margin = ca.SX(0, 1)
        activation = f_norm
    com, com_vel = fns.com(q, v)
    outputs = {
        "inverse_dynamics": residual / body_weight,
        "strength": margin,
        "friction": ca.vertcat(*friction) / body_weight if nc else ca.SX(0, 1),
        "cop": ca.vertcat(*cop) / body_weight if nc else ca.SX(0, 1),
        "com": com, "com_velocity": com_vel,
        "activation": activation,
    }
    point_options = {"cse": True, **(point_options or {})}
    return ca.Function("point_physics", [q, v, a, f_norm, w, tau_res], list(outputs.values()),
                       ["q", "v", "a", "f_norm", "contact", "tau_reserve"], list(outputs.keys()),
                       point_options)


def numeric_frame_offsets(sym, frame: str, heel: str, toe: str, q0: np.ndarray) -> tuple[float, float]:
    """x offsets of the heel and toe frames from the contact frame origin at posture ``q0`` (m)."""
    qs = ca.SX.sym("q", sym.nq)
    f = ca.Function("support_points", [qs],
                    [sym.frame_position(qs, frame), sym.frame_position(qs, heel), sym.frame_position(qs, toe)])
    origin, heel_p, toe_p = (np.array(x).ravel() for x in f(q0))
    return float(heel_p[0] - origin[0]), float(toe_p[0] - origin[0])
