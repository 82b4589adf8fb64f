"""Muscles as a force element. ``activation = "bound"``: normalized forces f_i/F_i are the variables,
0 <= f_i <= N_i(q, v) (forces may change at once unless the activation_dynamics goal limits their rate).
``activation = "dynamics"``: activations a_i are states driven by excitations e_i (controls, 0..1) through
De Groote et al.'s first-order dynamics, and f_i = a_i N_i(q, v)."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows
from iid_pin.model.activation import ACTIVATION_TIME, DEACTIVATION_TIME, SMOOTHING, activation_derivative
from iid_pin.model.muscles import path_length, strength

STRENGTH_MODELS = ("constant", "hill_rigid_tendon")
ACTIVATION_MODELS = ("bound", "dynamics")
MAX_FORCE_RATIO = 2.0   # eccentric force can exceed F_max (the force–velocity curve tops out near 1.8)


@dataclass
class Muscles:
    """All muscles of the model. ``strength``: "hill_rigid_tendon" (N_i = F_max f_L f_V cos α, DeGroote–
    Fregly 2016 curves) or "constant" (N_i = F_max, the seed's plain bound)."""

    name: str
    muscles: tuple
    strength: str
    activation: str = "bound"
    time_constants: tuple = (ACTIVATION_TIME, DEACTIVATION_TIME, SMOOTHING)
    kind: str = "muscle"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        settings = {"strength": table.string("strength", "hill_rigid_tendon", choices=STRENGTH_MODELS),
                    "activation": table.string("activation", "bound", choices=ACTIVATION_MODELS),
                    "activation_time": table.number("activation_time", ACTIVATION_TIME, low=1e-4, high=1.0),
                    "deactivation_time": table.number("deactivation_time", DEACTIVATION_TIME, low=1e-4, high=1.0),
                    "smoothing": table.number("smoothing", SMOOTHING, low=1e-3, high=1e3)}
        if settings["activation"] == "bound":
            for key in ("activation_time", "deactivation_time", "smoothing"):
                if key in table.data:
                    raise table.error(key, 'is for activation = "dynamics"')
        return settings

    @classmethod
    def build(cls, name, settings, model, key):
        constants = (settings["activation_time"], settings["deactivation_time"], settings["smoothing"])
        return cls(name, tuple(model.muscles), settings["strength"], settings["activation"], constants)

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
        if self.activation == "dynamics":
            return [PointVariables("activation", np.zeros(n), np.ones(n), np.full(n, 0.05), self.names),
                    PointVariables("excitation", np.zeros(n), np.ones(n), np.full(n, 0.05), self.names)]
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        return [PointVariables("f_norm", np.zeros(n), np.full(n, upper), np.full(n, 0.05), self.names)]

    def guess_from(self, outputs: dict) -> dict:
        """Scaled variable values (size, K) from a previous solution's outputs."""
        if self.activation == "dynamics":
            guess = {"activation": np.clip(outputs[f"{self.name}_activation"], 0.0, 1.0)}
            if f"{self.name}_excitation" in outputs:
                guess["excitation"] = np.clip(outputs[f"{self.name}_excitation"], 0.0, 1.0)
            return guess
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        force = outputs[f"{self.name}_force"]
        return {"f_norm": np.clip(force / self.max_force[:, None], 0.0, upper)}

    def point(self, inputs, u: dict) -> PointContribution:
        nv = inputs.v.shape[0]
        if not self.muscles:
            return PointContribution(ca.SX(nv, 1))
        max_force = ca.DM(self.max_force)
        lengths = ca.vertcat(*[path_length(m, inputs.link_pose) for m in self.muscles])
        dl_dq = ca.jacobian(lengths, inputs.q)
        lengthening = ca.mtimes(dl_dq, inputs.v)
        arms = -dl_dq
        out_rows, derivatives, extra = [], {}, []
        if self.strength == "constant":
            n_max = max_force
        else:
            n_max = ca.vertcat(*[strength(m, lengths[i], lengthening[i]) for i, m in enumerate(self.muscles)])
        n = len(self.muscles)
        if self.activation == "dynamics":
            activation, excitation = u["activation"], u["excitation"]
            force = activation * n_max
            derivatives["activation"] = activation_derivative(activation, excitation, *self.time_constants)
            extra.append(PointOutput(f"{self.name}_excitation", excitation, "1", ["muscle"], (n,), self.names,
                                     "neural excitation e_i (control)", in_nlp=True))
        else:
            force = u["f_norm"] * max_force
            activation = u["f_norm"] if self.strength == "constant" else force / n_max
            if self.strength != "constant":
                out_rows.append(rows("muscle strength", (force - n_max) / max_force,
                                     [f"strength {m}" for m in self.names]))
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
        return PointContribution(ca.mtimes(arms.T, force), out_rows, outputs + extra, derivatives=derivatives)
