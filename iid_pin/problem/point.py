"""The physics at one constraint point, assembled from the force elements: inverse dynamics
rnea(q, v, a) = Σ_e τ_e, each element's labelled rows, and every named output.

All point quantities are SX of one stacked input z = [q; v; a; u; t; p] (u: every element's variables,
p: the problem's parameters), so one Function is compiled once per model and set-up and mapped over all
points; parameters are inputs, never constants baked into the code."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointInputs, PointOutput

FORCE_KINDS = ("muscle", "contact", "reserve")   # other kinds (loads, loop closures) count as contact
ACTUATOR_KINDS = {"joint_torque": "muscle"}     # the person's own actuators beside the muscles


@dataclass
class PointModel:
    """Symbols and expressions of one point, with the layout of z and of every output."""

    z: ca.SX
    z_sizes: dict                 # "q", "v", "a", "u", "t", "p" -> rows
    residual: ca.SX               # inverse-dynamics residual / body weight (nv)
    rows: list                    # (element name, PointRows)
    outputs: dict                 # name -> PointOutput (model outputs com, com_velocity, tau_* included)
    costs: dict                   # element name -> (weight, per-point integrand SX)
    variables: list               # (element name, PointVariables) in z order
    states: list                  # (element name, block name, output name of its derivative)


def assemble(elements: list, sym, person_sym, body_weight: float, parameter_names: list) -> PointModel:
    """Build every element's point contribution on shared symbols."""
    nq, nv = sym.nq, sym.nv
    q, v, a, t = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv), ca.SX.sym("t")
    variables = [(e.name, block) for e in elements for block in e.variables()]
    u_parts = {(name, b.name): ca.SX.sym(f"{name}_{b.name}", b.size) for name, b in variables}
    u = ca.vertcat(*u_parts.values()) if u_parts else ca.SX(0, 1)
    p = ca.SX.sym("p", len(parameter_names))
    poses = {}

    def link_pose(link):
        # each link's forward kinematics once, shared by every element
        if link not in poses:
            poses[link] = sym.frame_pose(q, link)
        return poses[link]

    inputs = PointInputs(q, v, a, t, {n: p[i] for i, n in enumerate(parameter_names)}, link_pose)
    residual = sym.rnea(q, v, a)
    by_kind = {kind: ca.SX(nv, 1) for kind in FORCE_KINDS}
    rows, outputs, costs, states = [], {}, {}, []
    for e in elements:
        own = {b.name: u_parts[(e.name, b.name)] for b in e.variables()}
        contribution = e.point(inputs, own)
        residual = residual - contribution.generalized_force
        kind = ACTUATOR_KINDS.get(e.kind, e.kind if e.kind in FORCE_KINDS else "contact")
        by_kind[kind] = by_kind[kind] + contribution.generalized_force
        rows += [(e.name, r) for r in contribution.rows]
        for out in contribution.outputs:
            if out.name in outputs:
                raise ValueError(f"two elements export an output named {out.name!r}")
            outputs[out.name] = out
        if contribution.cost is not None:
            costs[e.name] = (e.weight, contribution.cost)
        for block, derivative in contribution.derivatives.items():
            name = f"d_{e.name}_{block}"
            size = next(b.size for b in e.variables() if b.name == block)
            outputs[name] = PointOutput(name, derivative, "1/s", ["component"], (size,), [],
                                        f"time derivative of {e.name} {block}")
            states.append((e.name, block, name))
    axes = ["x", "y", "z"]
    outputs["com"] = PointOutput("com", person_sym.com(q), "m", ["xyz"], (3,), axes,
                                 "centre of mass of the person (environment bodies left out), world frame", in_nlp=True)
    outputs["com_velocity"] = PointOutput("com_velocity", person_sym.com_velocity(q, v), "m/s", ["xyz"], (3,), axes,
                                          "centre-of-mass velocity of the person, world frame", in_nlp=True)
    outputs["angular_momentum"] = PointOutput("angular_momentum", person_sym.angular_momentum(q, v), "kg m^2/s",
                                              ["xyz"], (3,), axes,
                                              "whole-body angular momentum of the person about its centre of mass, world axes")
    for kind, tau in by_kind.items():
        outputs[f"tau_{kind}"] = PointOutput(f"tau_{kind}", tau, "N m", ["joint"], (nv,), [],
                                             f"generalized force of the {kind} elements")
    for name, (_, cost) in costs.items():
        outputs[f"cost_{name}"] = PointOutput(f"cost_{name}", cost, "1", [], (), [], f"cost integrand of {name}")
    z = ca.vertcat(q, v, a, u, t, p)
    sizes = {"q": nq, "v": nv, "a": nv, "u": u.shape[0], "t": 1, "p": p.shape[0]}
    return PointModel(z, sizes, residual / body_weight, rows, outputs, costs, variables, states)


def point_function(pm: PointModel, requested: list) -> tuple[ca.Function, list]:
    """The NLP's point Function z -> y = [inverse dynamics; element rows; requested outputs], and the row
    count of each of those blocks (in that order)."""
    parts = [pm.residual] + [r.expr for _, r in pm.rows] + [ca.vec(pm.outputs[n].expr) for n in requested]
    sizes = [int(x.shape[0]) for x in parts]
    fn = ca.Function("point_physics", [pm.z], [ca.vertcat(*parts)], ["z"], ["y"], {"cse": True})
    return fn, sizes


def output_function(pm: PointModel) -> ca.Function:
    """z -> every named output (column-major flattened), for reading a solution back."""
    names = list(pm.outputs)
    exprs = [ca.vec(ca.SX(pm.outputs[n].expr)) for n in names]
    return ca.Function("point_outputs", [pm.z], exprs, ["z"], names, {"cse": True})


def output_size(out: PointOutput) -> int:
    return int(np.prod(out.shape)) if out.shape else 1
