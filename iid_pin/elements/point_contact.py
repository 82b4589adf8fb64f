"""A unilateral point contact of a frame against a plane n·p = height: a normal force ≥ 0 and tangential
forces within a friction pyramid (or the smooth quadratic cone), applied at the frame origin."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows
from iid_pin.base.errors import UserError


def tangents(normal: np.ndarray, planar: bool) -> list:
    """Unit tangent directions of the plane: world x projected on it (y if x is normal), then n × t1."""
    for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        t1 = axis - axis.dot(normal) * normal
        if np.linalg.norm(t1) > 1e-6:
            t1 = t1 / np.linalg.norm(t1)
            return [t1] if planar else [t1, np.cross(normal, t1)]
    raise AssertionError("unreachable: a unit normal is never parallel to both x and y")


@dataclass
class PointContact:
    """Variables per point: tangential force(s) then the normal force, in body weights."""

    name: str
    frame: str
    normal: np.ndarray
    tangents: list
    height: float
    friction: float
    cone: str
    height_row: bool
    maximum: float
    body_weight: float
    jacobian: ca.Function     # q -> 6 x nv frame Jacobian (world axes, frame origin)
    origin: ca.Function       # q -> frame origin (3)
    kind: str = "contact"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        normal = table.raw("normal", [0.0, 0.0, 1.0])
        if (not isinstance(normal, list) or len(normal) != 3
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in normal)
                or not np.all(np.isfinite(normal)) or np.linalg.norm(normal) < 1e-9):
            raise table.error("normal", f"must be a non-zero vector of three numbers, got {normal!r}")
        return {"frame": table.string("frame", required=True), "normal": [float(x) for x in normal],
                "height": table.number("height", 0.0), "friction": table.number("friction", 0.8, low=0.0),
                "cone": table.string("cone", "pyramid", choices=("pyramid", "quadratic")),
                "planar": table.boolean("planar", False), "height_row": table.boolean("height_row", False),
                "max": table.number("max", 10.0, low=0.0)}

    @classmethod
    def build(cls, name, settings, model, key):
        frame = model.check_frame(settings["frame"], f"{key}.frame")
        normal = np.asarray(settings["normal"], float)
        normal = normal / np.linalg.norm(normal)
        if settings["planar"] and abs(normal[1]) > 1e-9:
            raise UserError(f"a planar contact (in the x-z plane) needs a normal with no y part, got "
                            f"{settings['normal']}", file=model.problem_file, key=f"{key}.normal")
        q = ca.SX.sym("q", model.sym.nq)
        jac = ca.Function(f"jacobian_{name}", [q], [model.sym.frame_jacobian(q, frame)])
        origin = ca.Function(f"origin_{name}", [q], [model.sym.frame_position(q, frame)])
        return cls(name, frame, normal, tangents(normal, settings["planar"]), settings["height"],
                   settings["friction"], settings["cone"], settings["height_row"], settings["max"],
                   model.body_weight, jac, origin)

    def _directions(self) -> np.ndarray:
        """3 x n: the world direction of each variable (tangents, then the normal)."""
        return np.column_stack(self.tangents + [self.normal])

    def variables(self) -> list:
        nt = len(self.tangents)
        labels = [f"Ft{i + 1}/BW" for i in range(nt)] + ["Fn/BW"]
        lower = np.r_[-self.maximum * np.ones(nt), 0.0]
        return [PointVariables("force", lower, self.maximum * np.ones(nt + 1), np.r_[np.zeros(nt), 0.5], labels)]

    def guess_from(self, outputs: dict) -> dict:
        force = outputs.get(f"{self.name}_force")
        if force is None:
            return {}
        block = self.variables()[0]
        scaled = self._directions().T @ np.asarray(force, float) / self.body_weight
        return {"force": np.clip(scaled, block.lower[:, None], block.upper[:, None])}

    def point(self, inputs, u: dict) -> PointContribution:
        w = u["force"]
        nt = len(self.tangents)
        force = ca.DM(self._directions()) @ w * self.body_weight
        tau = self.jacobian(inputs.q)[0:3, :].T @ force
        ft, fn = w[0:nt], w[nt]
        if self.cone == "pyramid":
            facets = ca.vertcat(*[s * ft[i] - self.friction * fn for i in range(nt) for s in (1, -1)])
            labels = [f"friction {self.name} t{i + 1} {s}" for i in range(nt) for s in "+-"]
        else:
            facets = ca.sumsqr(ft) - (self.friction * fn) ** 2
            labels = [f"friction {self.name}"]
        position = self.origin(inputs.q)
        out_rows = [rows("friction", facets, labels)]
        if self.height_row:
            out_rows.append(rows("on plane", ca.dot(ca.DM(self.normal), position) - self.height,
                                 [f"{self.name} on plane"], 0.0, 0.0))
        axes = ["x", "y", "z"]
        outputs = [
            PointOutput(f"{self.name}_force", force, "N", ["xyz"], (3,), axes, "contact force on the body, world frame"),
            PointOutput(f"{self.name}_position", position, "m", ["xyz"], (3,), axes, "contact point, world frame"),
        ]
        return PointContribution(tau, out_rows, outputs)
