"""A coordinate coupler: joints that follow another coordinate, q_t = f(q_c) (the knee's translations kept
as joints by ``iid-pin import-osim --coupled-translations joints``), from the URDF's ``<couplers>``
(iid_pin.model.couplers).

The residual φ(q) = q_t − f(q_c), one row per coupled joint, is held like a loop closure at
``level = "position"`` (iid_pin.elements.loop_closure): φ = 0, J v = 0 and J a + γ = 0 at every point, the
coupled joints being dependent coordinates (``[coordinates.NAME] parameterization = "dependent"``). The
constraint force λ (N along a prismatic joint, N m about a revolute one) enters the dynamics as Jᵀ λ: it
carries the coupled joints' share of the muscle and inertial forces to the coordinate, so the coordinate's
row of inverse dynamics is the 1-DOF Lagrangian's (the total derivative through f).
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables
from iid_pin.elements.loop_closure import holonomic_functions, holonomic_rows
from iid_pin.base.errors import UserError


@dataclass
class CoordinateCoupler:
    """Variables per point: λ per coupled joint, in body weights (N, or N m)."""

    name: str
    components: list          # the coupled joints (one held component each)
    maximum: float
    body_weight: float
    position: ca.Function     # q -> φ
    jacobian: ca.Function     # q -> J = ∂φ/∂q
    drift: ca.Function        # (q, v) -> γ = ∂(J v)/∂q · v
    level: str = "position"
    kind: str = "loop"

    @staticmethod
    def read(table) -> dict:
        """The element's settings: ``joints`` (default: every coupler of the URDF), ``max`` (body weights)."""
        return {"joints": table.string_list("joints", []), "max": table.number("max", 50.0, low=0.0)}

    @classmethod
    def build(cls, name, settings, model, key):
        couplers = list(model.couplers)
        known = [c.joint for c in couplers]
        if not couplers:
            raise UserError("the model has no <couplers> (import it with --coupled-translations joints)",
                            file=model.problem_file, key=key)
        for joint in settings["joints"]:
            if joint not in known:
                raise UserError(f"joint {joint!r} has no coupler in the model; coupled joints: {', '.join(known)}",
                                file=model.problem_file, key=f"{key}.joints")
        chosen = [c for c in couplers if not settings["joints"] or c.joint in settings["joints"]]
        sym = model.sym
        q, v = ca.SX.sym("q", sym.nq), ca.SX.sym("v", sym.nv)
        phi = ca.vertcat(*[q[model.joint_index(c.joint, key)] - c.value(q[model.joint_index(c.coordinate, key)])
                           for c in chosen])
        return cls(name, [c.joint for c in chosen], settings["max"], model.body_weight,
                   *holonomic_functions(f"coupler_{name}", q, v, phi))

    def variables(self) -> list:
        n = len(self.components)
        return [PointVariables("force", -self.maximum * np.ones(n), self.maximum * np.ones(n), np.zeros(n),
                               [f"{c}/BW" for c in self.components])]

    def guess_from(self, outputs: dict) -> dict:
        force = outputs.get(f"{self.name}_force")
        if force is None:
            return {}
        return {"force": np.clip(np.asarray(force, float) / self.body_weight, -self.maximum, self.maximum)}

    def point(self, inputs, u: dict) -> PointContribution:
        lam = u["force"] * self.body_weight
        held = self.components
        out_rows, J, phi = holonomic_rows(self, inputs, held, everywhere=True)
        outputs = [PointOutput(f"{self.name}_force", lam, "N | N m", ["joint"], (len(held),), list(held),
                               "constraint force along (about) each coupled joint"),
                   PointOutput(f"{self.name}_residual", phi, "m | rad", ["joint"], (len(held),), list(held),
                               "coupled joint minus f(coordinate)")]
        return PointContribution(J.T @ lam, out_rows, outputs)
