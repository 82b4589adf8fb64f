"""A sagittal foot on a level floor: force (F_x, F_z) and moment M_y at a foot frame, with friction, the
centre of pressure between heel and toe, and optionally a heel that rises about the toe.

With a toe segment (``rear``): the wrench acts on the toe segment at ``frame`` (the toe tip) with its centre
of pressure between ``heel`` (there the metatarsal heads, below the MTP) and ``toe``, and a second force
(F_x, F_z) pushes the foot at the ``rear`` frame (the heel) while the foot is flat: the support rolls from
heel-and-forefoot to the forefoot when ``rear_lift_joint`` (the MTP) turns, and to the toe tip when
``heel_rise_joint`` does."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows


@dataclass
class FootContact:
    """Variables per point: [F_x, F_z] in body weights and M_y in body weight · m, world axes, at ``frame``."""

    name: str
    frame: str
    heel_offset: float        # heel and toe x offsets from the frame origin at the reference posture (m)
    toe_offset: float
    friction: float
    body_weight: float
    pivot: int | None         # coordinate index of the heel-rise joint
    pivot_name: str | None
    pivot_tolerance: float
    jacobian: ca.Function     # q -> 6 x nv frame Jacobian (world axes, frame origin)
    origin: ca.Function       # q -> frame origin (3)
    rear_jacobian: ca.Function | None = None   # q -> 6 x nv Jacobian of the rear frame (None: no rear force)
    rear_origin: ca.Function | None = None
    rear_lift: int | None = None               # coordinate index of the joint that lifts the rear
    rear_lift_name: str | None = None
    kind: str = "contact"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        return {"frame": table.string("frame", required=True), "heel": table.string("heel", required=True),
                "toe": table.string("toe", required=True), "friction": table.number("friction", 0.8, low=0.0),
                "heel_rise_joint": table.string("heel_rise_joint"),
                "heel_rise_tolerance": table.number("heel_rise_tolerance", 1e-4, low=0.0),
                "rear": table.string("rear"), "rear_lift_joint": table.string("rear_lift_joint")}

    @classmethod
    def build(cls, name, settings, model, key):
        frame, heel, toe = (model.check_frame(settings[k], f"{key}.{k}") for k in ("frame", "heel", "toe"))
        friction, pivot_name, tolerance = (settings[k] for k in ("friction", "heel_rise_joint", "heel_rise_tolerance"))
        pivot = None if pivot_name is None else model.joint_index(pivot_name, f"{key}.heel_rise_joint")
        q = ca.SX.sym("q", model.sym.nq)
        offsets = ca.Function("support_points", [q], [model.sym.frame_position(q, x) for x in (frame, heel, toe)])
        origin, heel_p, toe_p = (np.array(p).ravel() for p in offsets(model.q_reference))
        jac = ca.Function(f"jacobian_{name}", [q], [model.sym.frame_jacobian(q, frame)])
        origin_fn = ca.Function(f"origin_{name}", [q], [model.sym.frame_position(q, frame)])
        rear = {}
        if settings.get("rear") is not None:
            if settings.get("rear_lift_joint") is None:
                raise UserError("is needed with 'rear' (the joint that lifts the rear)", file=model.problem_file,
                                key=f"{key}.rear_lift_joint")
            rear_frame = model.check_frame(settings["rear"], f"{key}.rear")
            lift_name = settings["rear_lift_joint"]
            rear = dict(rear_jacobian=ca.Function(f"rear_jacobian_{name}", [q], [model.sym.frame_jacobian(q, rear_frame)]),
                        rear_origin=ca.Function(f"rear_origin_{name}", [q], [model.sym.frame_position(q, rear_frame)]),
                        rear_lift=model.joint_index(lift_name, f"{key}.rear_lift_joint"), rear_lift_name=lift_name)
        elif settings.get("rear_lift_joint") is not None:
            raise UserError("needs 'rear' (the frame the rear force acts at)", file=model.problem_file,
                            key=f"{key}.rear_lift_joint")
        return cls(name, frame, float(heel_p[0] - origin[0]), float(toe_p[0] - origin[0]), friction,
                   model.body_weight, pivot, pivot_name, tolerance, jac, origin_fn, **rear)

    def coordinate_bounds(self) -> dict:
        """The heel only lifts: the heel-rise angle (and the rear's lift angle) stays >= 0."""
        bounds = {} if self.pivot is None else {self.pivot_name: (0.0, None)}
        if self.rear_lift is not None:
            bounds[self.rear_lift_name] = (0.0, None)
        return bounds

    def variables(self) -> list:
        mid = 0.5 * (self.heel_offset + self.toe_offset)
        wrench = [PointVariables("wrench", np.array([-10.0, 0.0, -2.0]), np.array([10.0, 10.0, 2.0]),
                                 np.array([0.0, 1.0, -mid]), ["Fx/BW", "Fz/BW", "My/(BW m)"])]
        if self.rear_jacobian is None:
            return wrench
        return wrench + [PointVariables("rear", np.array([-10.0, 0.0]), np.array([10.0, 10.0]), np.zeros(2),
                                        ["rear Fx/BW", "rear Fz/BW"])]

    def guess_from(self, outputs: dict) -> dict:
        force, moment = outputs[f"{self.name}_force"], outputs[f"{self.name}_moment"]
        wrench = np.vstack([force[0], force[2], moment[1]]) / self.body_weight
        lo, hi = self.variables()[0].lower, self.variables()[0].upper
        guess = {"wrench": np.clip(wrench, lo[:, None], hi[:, None])}
        if self.rear_jacobian is not None:
            guess["rear"] = np.zeros((2, wrench.shape[1]))
        return guess

    def point(self, inputs, u: dict) -> PointContribution:
        w = u["wrench"]
        bw = self.body_weight
        fx, fz, my = w[0] * bw, w[1] * bw, w[2] * bw
        force = ca.vertcat(fx, 0, fz)
        moment = ca.vertcat(0, my, 0)
        tau = ca.mtimes(self.jacobian(inputs.q).T, ca.vertcat(force, moment))
        out_rows = [
            rows("friction", ca.vertcat(fx - self.friction * fz, -fx - self.friction * fz) / bw,
                 [f"friction {self.name} +", f"friction {self.name} -"]),
            # the COP offset d = -M_y/F_z lies in [heel, toe]: written without dividing by F_z
            rows("centre of pressure", ca.vertcat(self.heel_offset * fz + my, -my - self.toe_offset * fz) / bw,
                 [f"COP {self.name} heel", f"COP {self.name} toe"]),
        ]
        if self.pivot is not None:
            # While the heel is up (angle > 0) the floor pushes at the toe only, so the moment about the
            # toe vanishes: complementarity angle · M_y/BW = 0, relaxed to <= tolerance.
            out_rows.append(rows(f"heel rise {self.name}", inputs.q[self.pivot] * w[2],
                                 [f"heel rise {self.name}"], -np.inf, self.pivot_tolerance))
        if self.rear_jacobian is not None:
            # the rear pushes only while the foot is flat: (lift angle + heel-rise angle) · F_z,rear = 0, relaxed
            r = u["rear"]
            fx_r, fz_r = r[0] * bw, r[1] * bw
            rear_force = ca.vertcat(fx_r, 0, fz_r)
            tau = tau + ca.mtimes(self.rear_jacobian(inputs.q).T, ca.vertcat(rear_force, ca.SX.zeros(3)))
            lift = inputs.q[self.rear_lift] + (0 if self.pivot is None else inputs.q[self.pivot])
            out_rows += [
                rows("friction rear", ca.vertcat(r[0] - self.friction * r[1], -r[0] - self.friction * r[1]),
                     [f"friction {self.name} rear +", f"friction {self.name} rear -"]),
                rows(f"rear lift {self.name}", lift * r[1], [f"rear lift {self.name}"], -np.inf, self.pivot_tolerance),
            ]
            arm = self.rear_origin(inputs.q) - self.origin(inputs.q)
            force = force + rear_force
            moment = moment + ca.vertcat(0, arm[2] * fx_r - arm[0] * fz_r, 0)
        outputs = [
            PointOutput(f"{self.name}_force", force, "N", ["xyz"], (3,), ["x", "y", "z"],
                        "contact force on the body, world frame"),
            PointOutput(f"{self.name}_moment", moment, "N m", ["xyz"], (3,), ["x", "y", "z"],
                        "contact moment about the contact frame origin, world frame"),
            PointOutput(f"{self.name}_origin", self.origin(inputs.q), "m", ["xyz"], (3,), ["x", "y", "z"],
                        "contact frame origin, world frame"),
        ]
        return PointContribution(tau, out_rows, outputs)
