"""A loop closure: two frames of the model held together in chosen components (a hand on a crank handle,
a foot on a pedal, a four-bar linkage).

The residual φ(q) stacks the chosen components of the relative position p_b − p_a (world axes, or frame
a's axes) and of the relative rotation vector log3(R_b R_aᵀ) (world axes) or log3(R_aᵀ R_b) (frame a's
axes); for a planar loop about y, ``ry`` is the relative angle. The constraint wrench λ (one value per
component) enters the dynamics as J_cᵀ λ with J_c = ∂φ/∂q.

Two ways to hold the loop (``level``):

- ``"acceleration"`` (default): J_c a + γ = 0 at every point (γ = ∂(J_c v)/∂q · v), with φ = 0 and J_c v = 0 at
  the first point only. Imposing φ = 0 at every collocation point as well would make the constraint Jacobian
  rank-deficient (position, velocity and acceleration rows are linked through the collocation defects), which
  IPOPT sees as a failure of LICQ; index reduction avoids that at the price of drift between points, exported
  as ``<name>_drift`` so it can be checked.
- ``"position"``: φ = 0, J_c v = 0 and J_c a + γ = 0 at every point, for loops whose dependent coordinates
  (``[coordinates.NAME] parameterization = "dependent"``, one per held component) have no collocation: their
  q, v and a are free at every point and these rows define them (coordinate partitioning), so nothing is
  imposed twice and there is no drift.

Frames a and b are meant to coincide in the held components, and the relative rotation stays below π.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows
from iid_pin.base.errors import UserError

COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
LEVELS = ("acceleration", "position")
_SMALL = 1e-4     # 1 - cos θ below which θ/sin θ is taken from its series


def log3(R):
    """Rotation vector of a rotation matrix (angle below π), smooth at the identity."""
    c = ca.fmin(ca.fmax((R[0, 0] + R[1, 1] + R[2, 2] - 1) / 2, -1), 1)
    skew = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])   # sin θ · axis
    x = 1 - c
    safe = ca.fmax(x, _SMALL)
    exact = ca.acos(1 - safe) / ca.sqrt(safe * (2 - safe))          # θ / sin θ
    series = 1 + x / 3 + 2 * x * x / 15
    return ca.if_else(x < _SMALL, series, exact) * skew


def residual(R_a, p_a, R_b, p_b, expressed: str):
    """All six components [position; rotation] of frame b relative to frame a (world or a's axes)."""
    if expressed == "a":
        return ca.vertcat(R_a.T @ (p_b - p_a), log3(R_a.T @ R_b))
    return ca.vertcat(p_b - p_a, log3(R_b @ R_a.T))


def holonomic_functions(tag: str, q: ca.SX, v: ca.SX, phi: ca.SX) -> tuple[ca.Function, ca.Function, ca.Function]:
    """Named Functions of a holonomic residual φ(q): position q -> φ, jacobian q -> J = ∂φ/∂q and
    drift (q, v) -> γ = ∂(J v)/∂q · v (so that J a + γ is the residual's second time derivative)."""
    J = ca.jacobian(phi, q)
    gamma = ca.jacobian(J @ v, q) @ v
    return (ca.Function(f"{tag}_position", [q], [phi], ["q"], ["phi"]),
            ca.Function(f"{tag}_jacobian", [q], [J], ["q"], ["J"]),
            ca.Function(f"{tag}_drift", [q, v], [gamma], ["q", "v"], ["gamma"]))


def holonomic_rows(element, inputs, held: list, everywhere: bool) -> tuple[list, ca.SX, ca.SX]:
    """The rows J a + γ = 0, φ = 0 and J v = 0 of an element with ``position``, ``jacobian`` and ``drift``
    Functions, labelled per held component: at every point (``everywhere``), or the acceleration rows at the
    nodes and the others at the first point. Returns (rows, J, φ)."""
    q, v, a = inputs.q, inputs.v, inputs.a
    J, phi = element.jacobian(q), element.position(q)
    label = element.name
    out = [rows("acceleration", J @ a + element.drift(q, v), [f"{label} {c} acceleration" for c in held], 0.0, 0.0,
                at="all" if everywhere else "nodes"),
           rows("position", phi, [f"{label} {c} position" for c in held], 0.0, 0.0,
                at="all" if everywhere else "first"),
           rows("velocity", J @ v, [f"{label} {c} velocity" for c in held], 0.0, 0.0,
                at="all" if everywhere else "first")]
    return out, J, phi


def _labels(components):
    return [f"F{c}/BW" if len(c) == 1 else f"M{c[1]}/(BW m)" for c in components]


@dataclass
class LoopClosure:
    """Variables per point: the constraint wrench λ, one value per held component, in body weights
    (forces) and body weight · m (moments)."""

    name: str
    frame_a: str
    frame_b: str
    components: list
    expressed: str
    maximum: float
    body_weight: float
    position: ca.Function     # q -> φ (held components)
    jacobian: ca.Function     # q -> J_c = ∂φ/∂q
    drift: ca.Function        # (q, v) -> γ = ∂(J_c v)/∂q · v
    wrench_map: ca.Function   # q -> D_b (n x 6): the wrench on b is D_bᵀ λ (world axes, at b's origin)
    level: str = "acceleration"   # or "position": all three levels at every point (dependent coordinates)
    kind: str = "loop"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        components = table.string_list("components", list(COMPONENTS))
        for c in components:
            if c not in COMPONENTS:
                raise table.error("components", f"unknown component {c!r}; known: {', '.join(COMPONENTS)}")
        if not components or len(set(components)) != len(components):
            raise table.error("components", f"give each component at most once, at least one: {components!r}")
        return {"frame_a": table.string("frame_a", required=True), "frame_b": table.string("frame_b", required=True),
                "components": [c for c in COMPONENTS if c in components],
                "frame": table.string("frame", "world", choices=("world", "a")),
                "max": table.number("max", 20.0, low=0.0),
                "level": table.string("level", "acceleration", choices=LEVELS)}

    @classmethod
    def build(cls, name, settings, model, key):
        sym = model.sym
        if sym.nq != sym.nv:
            raise UserError(f"a loop closure needs nq = nv (1-dof joints); this model has nq = {sym.nq}, "
                            f"nv = {sym.nv}", file=model.problem_file, key=key)
        frame_a = model.check_frame(settings["frame_a"], f"{key}.frame_a")
        frame_b = model.check_frame(settings["frame_b"], f"{key}.frame_b")
        pick = [COMPONENTS.index(c) for c in settings["components"]]
        q, v = ca.SX.sym("q", sym.nq), ca.SX.sym("v", sym.nv)
        R_a, p_a = sym.frame_pose(q, frame_a)
        R_b, p_b = sym.frame_pose(q, frame_b)
        phi = residual(R_a, p_a, R_b, p_b, settings["frame"])[pick]
        # a small world-axes displacement (δp, δθ) of frame b, to read the wrench on b from λ
        delta = ca.SX.sym("delta", 6)
        moved = residual(R_a, p_a, (ca.SX.eye(3) + ca.skew(delta[3:6])) @ R_b, p_b + delta[0:3], settings["frame"])
        D_b = ca.substitute(ca.jacobian(moved[pick], delta), delta, ca.SX.zeros(6))
        tag = f"loop_{name}"
        return cls(name, frame_a, frame_b, list(settings["components"]), settings["frame"], settings["max"],
                   model.body_weight, *holonomic_functions(tag, q, v, phi),
                   ca.Function(f"{tag}_wrench_map", [q], [D_b], ["q"], ["D_b"]), settings.get("level", "acceleration"))

    def _scale(self) -> np.ndarray:
        return np.full(len(self.components), self.body_weight)   # N per BW; N m per BW m

    def variables(self) -> list:
        n = len(self.components)
        return [PointVariables("wrench", -self.maximum * np.ones(n), self.maximum * np.ones(n), np.zeros(n),
                               _labels(self.components))]

    def guess_from(self, outputs: dict) -> dict:
        wrench = outputs.get(f"{self.name}_wrench")
        if wrench is None:
            return {}
        return {"wrench": np.clip(np.asarray(wrench, float) / self._scale()[:, None], -self.maximum, self.maximum)}

    def point(self, inputs, u: dict) -> PointContribution:
        lam = u["wrench"] * self._scale()
        held = self.components
        out_rows, J, phi = holonomic_rows(self, inputs, held, self.level == "position")
        wrench_b = self.wrench_map(inputs.q).T @ lam
        axes = ["x", "y", "z"]
        outputs = [
            PointOutput(f"{self.name}_wrench", lam, "N | N m", ["component"], (len(held),), list(held),
                        f"constraint wrench components (N for x y z, N m for rx ry rz), {self.expressed} axes"),
            PointOutput(f"{self.name}_drift", phi, "m | rad", ["component"], (len(held),), list(held),
                        "position residual of the held components: discretization drift"),
            PointOutput(f"{self.name}_force_on_b", wrench_b[0:3], "N", ["xyz"], (3,), axes,
                        f"constraint force on {self.frame_b}, world frame"),
            PointOutput(f"{self.name}_moment_on_b", wrench_b[3:6], "N m", ["xyz"], (3,), axes,
                        f"constraint moment on {self.frame_b} about its origin, world frame"),
        ]
        return PointContribution(J.T @ lam, out_rows, outputs)
