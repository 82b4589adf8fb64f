"""Muscles as a force element: normalized forces f_i/F_i as variables, 0 <= f_i <= N_i(q, v)."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows
from iid_pin.model.muscles import path_length, strength

STRENGTH_MODELS = ("constant", "hill_rigid_tendon")
MAX_FORCE_RATIO = 2.0   # eccentric force can exceed F_max (the force–velocity curve tops out near 1.8)


@dataclass
class Muscles:
    """All muscles of the model. ``strength``: "hill_rigid_tendon" (N_i = F_max f_L f_V cos α, DeGroote–
    Fregly 2016 curves) or "constant" (N_i = F_max, the seed's plain bound)."""

    name: str
    muscles: tuple
    strength: str
    kind: str = "muscle"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        return {"strength": table.string("strength", "hill_rigid_tendon", choices=STRENGTH_MODELS)}

    @classmethod
    def build(cls, name, settings, model, key):
        return cls(name, tuple(model.muscles), settings["strength"])

    @property
    def names(self) -> list:
        return [m.name for m in self.muscles]

    @property
    def max_force(self) -> np.ndarray:
        return np.array([m.max_isometric_force for m in self.muscles])

    def variables(self) -> list:
        n = len(self.muscles)
        if n == 0:
            return []
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        return [PointVariables("f_norm", np.zeros(n), np.full(n, upper), np.full(n, 0.05), self.names)]

    def guess_from(self, outputs: dict) -> dict:
        """Scaled variable values (size, K) from a previous solution's outputs."""
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        force = outputs[f"{self.name}_force"]
        return {"f_norm": np.clip(force / self.max_force[:, None], 0.0, upper)}

    def point(self, inputs, u: dict) -> PointContribution:
        nv = inputs.v.shape[0]
        if not self.muscles:
            return PointContribution(ca.SX(nv, 1))
        f_norm = u["f_norm"]
        max_force = ca.DM(self.max_force)
        force = f_norm * max_force
        lengths = ca.vertcat(*[path_length(m, inputs.link_pose) for m in self.muscles])
        dl_dq = ca.jacobian(lengths, inputs.q)
        lengthening = ca.mtimes(dl_dq, inputs.v)
        arms = -dl_dq
        out_rows = []
        if self.strength == "constant":
            n_max = max_force
            activation = f_norm
        else:
            n_max = ca.vertcat(*[strength(m, lengths[i], lengthening[i]) for i, m in enumerate(self.muscles)])
            out_rows.append(rows("muscle strength", (force - n_max) / max_force,
                                 [f"strength {m}" for m in self.names]))
            activation = force / n_max
        n = len(self.muscles)
        outputs = [
            PointOutput(f"{self.name}_force", force, "N", ["muscle"], (n,), self.names, "muscle force f_i"),
            PointOutput(f"{self.name}_strength", n_max if isinstance(n_max, ca.SX) else ca.SX(n_max), "N",
                        ["muscle"], (n,), self.names, "muscle strength N_i, the upper bound of f_i"),
            PointOutput(f"{self.name}_activation", activation, "1", ["muscle"], (n,), self.names,
                        "f_i / N_i (force over strength)", in_nlp=True),
            PointOutput(f"{self.name}_length", lengths, "m", ["muscle"], (n,), self.names,
                        "musculotendon path length"),
            PointOutput(f"{self.name}_lengthening_velocity", lengthening, "m/s", ["muscle"], (n,), self.names,
                        "musculotendon lengthening velocity"),
            PointOutput(f"{self.name}_moment_arm", arms, "m", ["muscle", "joint"], (n, nv), [],
                        "moment arm r = -dL/dq"),
        ]
        return PointContribution(ca.mtimes(arms.T, force), out_rows, outputs)
