"""Muscles as a force element. ``activation = "bound"``: normalized forces f_i/F_i are the variables,
0 <= f_i <= N_i(q, v) (forces may change at once unless the activation_dynamics goal limits their rate).
``activation = "dynamics"``: activations a_i are states driven by excitations e_i (controls, 0..1) through
De Groote et al.'s first-order dynamics, and f_i = a_i N_i(q, v)."""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows
from iid_pin.model.activation import ACTIVATION_TIME, DEACTIVATION_TIME, SMOOTHING, activation_derivative
from iid_pin.errors import UserError
from iid_pin.model.muscles import (TENDON_STRAIN, active_force_length, compliant_fiber_state, equilibrium_residual,
                                   fiber_state, force_velocity, passive_force_length, path_length, strength)
from iid_pin.problem.toml_reader import suggest

STRENGTH_MODELS = ("constant", "hill_rigid_tendon")
ACTIVATION_MODELS = ("bound", "dynamics")
RATE_ROW_SCALE = 0.01    # s: the activation-dynamics rows in activation per 10 ms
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
    compliant: tuple = ()          # indices of the muscles with a compliant tendon
    tendon_strain: float = TENDON_STRAIN
    kind: str = "muscle"

    @property
    def instant_forces(self) -> bool:
        """Whether the forces may change at once between points: yes with the bound form, no with
        activation dynamics (f = a·N, a a continuous state)."""
        return self.activation != "dynamics"

    @staticmethod
    def read(table) -> dict:
        """The element's settings from its problem-file table (checked strictly)."""
        settings = {"strength": table.string("strength", "hill_rigid_tendon", choices=STRENGTH_MODELS),
                    "activation": table.string("activation", "bound", choices=ACTIVATION_MODELS),
                    "activation_time": table.number("activation_time", ACTIVATION_TIME, low=1e-4, high=1.0),
                    "deactivation_time": table.number("deactivation_time", DEACTIVATION_TIME, low=1e-4, high=1.0),
                    "smoothing": table.number("smoothing", SMOOTHING, low=1e-3, high=1e3),
                    "compliant_tendon": table.raw("compliant_tendon", False),
                    "tendon_strain": table.number("tendon_strain", TENDON_STRAIN, low=1e-3, high=0.5)}
        compliant = settings["compliant_tendon"]
        if not (isinstance(compliant, bool) or (isinstance(compliant, list) and all(isinstance(m, str) for m in compliant))):
            raise table.error("compliant_tendon", f"must be true, false or a list of muscle names, got {compliant!r}")
        if compliant and settings["activation"] != "dynamics":
            raise table.error("compliant_tendon", 'compliant tendons need activation = "dynamics"')
        if settings["activation"] == "bound":
            for key in ("activation_time", "deactivation_time", "smoothing"):
                if key in table.data:
                    raise table.error(key, 'is for activation = "dynamics"')
        return settings

    @classmethod
    def build(cls, name, settings, model, key):
        constants = (settings["activation_time"], settings["deactivation_time"], settings["smoothing"])
        names = [m.name for m in model.muscles]
        chosen = settings["compliant_tendon"]
        chosen = names if chosen is True else (chosen or [])
        for muscle in chosen:
            if muscle not in names:
                raise UserError(f"unknown muscle {muscle!r}{suggest(muscle, names)}; the model's muscles: "
                                f"{', '.join(names)}", file=model.problem_file, key=f"{key}.compliant_tendon")
        compliant = tuple(i for i, n in enumerate(names) if n in chosen)
        return cls(name, tuple(model.muscles), settings["strength"], settings["activation"], constants, compliant,
                   settings["tendon_strain"])

    @property
    def compliant_names(self) -> list:
        return [self.muscles[i].name for i in self.compliant]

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
            bound = self._rate_bound
            blocks = [PointVariables("activation", np.zeros(n), np.ones(n), np.full(n, 0.05), self.names),
                      PointVariables("excitation", np.zeros(n), np.ones(n), np.full(n, 0.05), self.names),
                      PointVariables("activation_rate", np.full(n, -bound), np.full(n, bound), np.zeros(n),
                                     self.names)]
            c = len(self.compliant)
            if c:
                # normalized tendon force F̃_T (a state) and its rate (the control), De Groote et al.'s implicit form
                blocks += [PointVariables("tendon_force", np.zeros(c), np.full(c, 5.0), np.full(c, 0.1),
                                          self.compliant_names),
                           PointVariables("tendon_force_rate", np.full(c, -100.0), np.full(c, 100.0), np.zeros(c),
                                          self.compliant_names)]
            return blocks
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        return [PointVariables("f_norm", np.zeros(n), np.full(n, upper), np.full(n, 0.05), self.names)]

    @property
    def _rate_bound(self) -> float:
        """|da/dt| (1/s) never exceeds this: the rate factor is at most 1/(τ_a c) + c/τ_d with c = ½ + 3a/2
        in [½, 2], times |e − a| ≤ 1."""
        activation_time, deactivation_time, _ = self.time_constants
        return 2.0 / activation_time + 2.0 / deactivation_time

    def guess_from(self, outputs: dict) -> dict:
        """Scaled variable values (size, K) from a previous solution's outputs."""
        if self.activation == "dynamics":
            guess = {"activation": np.clip(outputs[f"{self.name}_activation"], 0.0, 1.0)}
            if f"{self.name}_excitation" in outputs:
                guess["excitation"] = np.clip(outputs[f"{self.name}_excitation"], 0.0, 1.0)
                rate = np.array(activation_derivative(guess["activation"], guess["excitation"], *self.time_constants))
                guess["activation_rate"] = np.clip(rate, -self._rate_bound, self._rate_bound)
            if self.compliant and f"{self.name}_tendon_force" in outputs:
                guess["tendon_force"] = np.clip(outputs[f"{self.name}_tendon_force"]
                                                / self.max_force[list(self.compliant), None], 0.0, 5.0)
            return guess
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        force = outputs[f"{self.name}_force"]
        return {"f_norm": np.clip(force / self.max_force[:, None], 0.0, upper)}

    def _compliant(self, inputs, u, lengths, lengthening, force, n_max, out_rows, derivatives, extra, fibers):
        """Compliant-tendon muscles: force F_max F̃_T, fibre equilibrium as a path constraint, the tendon force as
        an output, and their fibre state in ``fibers`` (lists of length, velocity, force, active force)."""
        ft, rate = u["tendon_force"], u["tendon_force_rate"]
        derivatives["tendon_force"] = rate
        force, n_max = ca.SX(force), ca.SX(n_max)
        residuals = []
        for k, i in enumerate(self.compliant):
            m = self.muscles[i]
            args = (lengths[i], lengthening[i], ft[k], rate[k], self.tendon_strain)
            residuals.append(equilibrium_residual(m, lengths[i], lengthening[i], u["activation"][i], ft[k], rate[k],
                                                  self.tendon_strain))
            l_fiber, v_fiber, cos_a = compliant_fiber_state(m, *args)
            l_norm = l_fiber / m.optimal_fiber_length
            v_norm = v_fiber / (m.max_contraction_velocity * m.optimal_fiber_length)
            force[i] = m.max_isometric_force * ft[k]
            # strength: what full activation would give at this fibre state
            active = active_force_length(l_norm) * force_velocity(v_norm)
            n_max[i] = m.max_isometric_force * (active + passive_force_length(l_norm)) * cos_a
            fibers[0][i], fibers[1][i] = l_fiber, v_fiber
            fibers[2][i] = m.max_isometric_force * ft[k] / cos_a
            fibers[3][i] = m.max_isometric_force * u["activation"][i] * active
        names = self.compliant_names
        c = len(names)
        out_rows.append(rows("fibre equilibrium", ca.vertcat(*residuals), [f"equilibrium {m}" for m in names], 0.0, 0.0))
        extra.append(PointOutput(f"{self.name}_tendon_force",
                                 ft * ca.DM([self.muscles[i].max_isometric_force for i in self.compliant]),
                                 "N", ["muscle"], (c,), names, "tendon force of the compliant-tendon muscles"))
        return force, n_max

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
        rigid = [fiber_state(m, lengths[i], lengthening[i]) for i, m in enumerate(self.muscles)]
        fibers = [[r[0] for r in rigid], [r[1] for r in rigid], [None] * n, [None] * n]   # length, velocity, forces
        if self.activation == "dynamics":
            activation, excitation = u["activation"], u["excitation"]
            force = activation * n_max
            # da/dt is a variable held to De Groote's dynamics by a path constraint (in units of 0.01 s), so the
            # collocation defects stay linear in it: SVJ Hermite–Simpson N = 40/60/75 took 114/142/161
            # iterations this way against 155/180/201 with the expression inside the defects.
            rate = u["activation_rate"]
            out_rows.append(rows("activation dynamics", RATE_ROW_SCALE * (rate - activation_derivative(
                activation, excitation, *self.time_constants)), [f"activation rate {m}" for m in self.names],
                0.0, 0.0))
            derivatives["activation"] = rate
            extra.append(PointOutput(f"{self.name}_excitation", excitation, "1", ["muscle"], (n,), self.names,
                                     "neural excitation e_i (control)", in_nlp=True))
            if self.compliant:
                force, n_max = self._compliant(inputs, u, lengths, lengthening, force, n_max, out_rows, derivatives,
                                               extra, fibers)
        else:
            force = u["f_norm"] * max_force
            activation = u["f_norm"] if self.strength == "constant" else force / n_max
            if self.strength != "constant":
                out_rows.append(rows("muscle strength", (force - n_max) / max_force,
                                     [f"strength {m}" for m in self.names]))
        for i in range(n):
            if fibers[2][i] is None:         # rigid tendon, no passive fibre force: the fibre carries f_i / cos(alpha)
                fibers[2][i] = fibers[3][i] = force[i] / rigid[i][2]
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
            PointOutput(f"{self.name}_fiber_length", ca.vertcat(*fibers[0]), "m", ["muscle"], (n,), self.names,
                        "fibre length (rigid tendon: from the path; compliant: from the tendon force)"),
            PointOutput(f"{self.name}_fiber_velocity", ca.vertcat(*fibers[1]), "m/s", ["muscle"], (n,), self.names,
                        "fibre lengthening velocity (> 0 lengthening)"),
            PointOutput(f"{self.name}_fiber_force", ca.vertcat(*fibers[2]), "N", ["muscle"], (n,), self.names,
                        "force along the fibre, active and passive (the muscle force over cos(pennation))"),
            PointOutput(f"{self.name}_active_fiber_force", ca.vertcat(*fibers[3]), "N", ["muscle"], (n,), self.names,
                        "active force along the fibre, a f_L f_V F_max"),
        ]
        return PointContribution(ca.mtimes(arms.T, force), out_rows, outputs + extra, derivatives=derivatives)
