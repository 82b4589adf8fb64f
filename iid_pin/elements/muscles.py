"""Muscles as a force element. ``activation = "bound"``: normalized forces f_i/F_i are the variables,
0 <= f_i <= N_i(q, v) (forces may change at once unless the activation_dynamics goal limits their rate).
``activation = "dynamics"``: activations a_i are states driven by excitations e_i (controls, 0..1) through
De Groote et al.'s first-order dynamics, and f_i = a_i N_i(q, v); with ``excitation = "eliminated"`` the
excitations are no variables: da/dt is held between its values at e = 0 and e = 1, and e is read back from
it. With ``passive_fiber_force`` or ``fiber_damping`` the force at zero activation P_i(q, v) is added:
P_i <= f_i <= N_i + P_i, f_i = a_i N_i + P_i."""

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows
from iid_pin.model.activation import (ACTIVATION_TIME, DEACTIVATION_TIME, SMOOTHING, activation_derivative,
                                     excitation_from_rate, increases_with_excitation)
from iid_pin.base.errors import UserError
from iid_pin.model.muscles import (TENDON_STRAIN, active_force_length, compliant_fiber_state, equilibrium_residual,
                                   fiber_state, force_velocity, passive_force, passive_force_length, path_length,
                                   strength)
from iid_pin.base.toml_reader import suggest

STRENGTH_MODELS = ("constant", "hill_rigid_tendon")
ACTIVATION_MODELS = ("bound", "dynamics")
EXCITATION_FORMS = ("variable", "eliminated")
RATE_ROW_SCALE = 0.01    # s: the activation-dynamics rows in activation per 10 ms
MAX_FORCE_RATIO = 2.0   # eccentric force can exceed F_max (the force–velocity curve tops out near 1.8)
PASSIVE_FORCE_RATIO = 2.0   # room above MAX_FORCE_RATIO for the passive force (bound form, f/F_max)


@dataclass
class Muscles:
    """All muscles of the model. ``strength``: "hill_rigid_tendon" (N_i = F_max f_L f_V cos α, DeGroote–
    Fregly 2016 curves) or "constant" (N_i = F_max, the seed's plain bound)."""

    name: str
    muscles: tuple
    strength: str
    activation: str = "bound"
    time_constants: tuple = (ACTIVATION_TIME, DEACTIVATION_TIME, SMOOTHING)   # scalars or one per muscle
    compliant: tuple = ()          # indices of the muscles with a compliant tendon
    tendon_strain: float = TENDON_STRAIN
    kind: str = "muscle"
    damping: bool = False          # rigid tendons: add each muscle's fibre damping force
    excitation: str = "variable"   # activation dynamics: excitations as controls, or "eliminated"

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
                    "activation_time": table.number("activation_time", None, low=1e-4, high=1.0),
                    "deactivation_time": table.number("deactivation_time", None, low=1e-4, high=1.0),
                    "smoothing": table.number("smoothing", SMOOTHING, low=1e-3, high=1e3),
                    "compliant_tendon": table.raw("compliant_tendon", False),
                    "tendon_strain": table.number("tendon_strain", TENDON_STRAIN, low=1e-3, high=0.5),
                    "passive_fiber_force": table.boolean("passive_fiber_force", None),
                    "fiber_damping": table.boolean("fiber_damping", False),
                    "excitation": table.string("excitation", "variable", choices=EXCITATION_FORMS),
                    "muscle": _muscle_overrides(table, _read_muscle_keys(table, None))}
        compliant = settings["compliant_tendon"]
        if not (isinstance(compliant, bool) or (isinstance(compliant, list) and all(isinstance(m, str) for m in compliant))):
            raise table.error("compliant_tendon", f"must be true, false or a list of muscle names, got {compliant!r}")
        if compliant and settings["activation"] != "dynamics":
            raise table.error("compliant_tendon", 'compliant tendons need activation = "dynamics"')
        if settings["activation"] == "bound":
            for key in ("activation_time", "deactivation_time", "smoothing"):
                if key in table.data:
                    raise table.error(key, 'is for activation = "dynamics"')
        if settings["strength"] == "constant":
            for key in ("passive_fiber_force", "fiber_damping", "active_force_width_scale"):
                if table.data.get(key):
                    raise table.error(key, 'is for strength = "hill_rigid_tendon"')
        return settings

    @classmethod
    def build(cls, name, settings, model, key):
        names = [m.name for m in model.muscles]
        chosen = settings["compliant_tendon"]
        chosen = names if chosen is True else (chosen or [])
        for muscle in chosen:
            if muscle not in names:
                raise UserError(f"unknown muscle {muscle!r}{suggest(muscle, names)}; the model's muscles: "
                                f"{', '.join(names)}", file=model.problem_file, key=f"{key}.compliant_tendon")
        compliant = tuple(i for i, n in enumerate(names) if n in chosen)
        muscles = _adjusted(model.muscles, settings, compliant, model.problem_file, key)
        constants = (
            _per_muscle(settings["activation_time"], [m.activation_time_constant for m in muscles]),
            _per_muscle(settings["deactivation_time"], [m.deactivation_time_constant for m in muscles]),
            settings["smoothing"])
        if settings["excitation"] == "eliminated":
            _check_eliminable(names, constants, model.problem_file, f"{key}.excitation")
        return cls(name, tuple(muscles), settings["strength"], settings["activation"], constants, compliant,
                   settings["tendon_strain"], damping=settings["fiber_damping"], excitation=settings["excitation"])

    def excitation_output(self) -> str:
        """The name of the excitation output, for a goal that reads it (KeyError when there is none)."""
        if self.activation != "dynamics":
            raise KeyError('excitations need muscles with activation = "dynamics"')
        if self.excitation == "eliminated":
            raise KeyError('the muscles have excitation = "eliminated" (no excitation variables for a goal to read): '
                           'use excitation = "variable"')
        return f"{self.name}_excitation"

    @property
    def zero_activation_force(self) -> bool:
        """Whether a rigid-tendon muscle exerts force at zero activation (passive fibre force or damping)."""
        return self.strength != "constant" and (self.damping or any(
            not m.ignore_passive_fiber_force for i, m in enumerate(self.muscles) if i not in self.compliant))

    def rigid_force(self, i: int, l_mt, v_mt, activation):
        """Force of rigid-tendon muscle i (N) at musculotendon length, lengthening velocity and activation:
        a N_i + P_i, as the point function computes it (N_i = F_max with the constant strength)."""
        m = self.muscles[i]
        n_max = m.max_isometric_force if self.strength == "constant" else strength(m, l_mt, v_mt)
        extra = passive_force(m, l_mt, v_mt, True, self.damping) if self.zero_activation_force else 0.0
        return activation * n_max + extra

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
            excitation = [] if self.excitation == "eliminated" else [
                PointVariables("excitation", np.zeros(n), np.ones(n), np.full(n, 0.05), self.names)]
            blocks = [PointVariables("activation", np.zeros(n), np.ones(n), np.full(n, 0.05), self.names),
                      *excitation, PointVariables("activation_rate", -bound, bound, np.zeros(n), self.names)]
            c = len(self.compliant)
            if c:
                # normalized tendon force F̃_T (a state) and its rate (the control), De Groote et al.'s implicit form
                blocks += [PointVariables("tendon_force", np.zeros(c), np.full(c, 5.0), np.full(c, 0.1),
                                          self.compliant_names),
                           PointVariables("tendon_force_rate", np.full(c, -100.0), np.full(c, 100.0), np.zeros(c),
                                          self.compliant_names)]
            return blocks
        upper = 1.0 if self.strength == "constant" else MAX_FORCE_RATIO
        lower = 0.0
        if self.zero_activation_force:       # the passive force adds to the active; damping may pull it below 0
            upper, lower = upper + PASSIVE_FORCE_RATIO, -1.0 if self.damping else 0.0
        return [PointVariables("f_norm", np.full(n, lower), np.full(n, upper), np.full(n, 0.05), self.names)]

    @property
    def _rate_bound(self) -> np.ndarray:
        """|da/dt| (1/s) per muscle never exceeds this: the rate factor is at most 1/(τ_a c) + c/τ_d with
        c = ½ + 3a/2 in [½, 2], times |e − a| ≤ 1."""
        activation_time, deactivation_time, _ = (np.asarray(t, float) for t in self.time_constants)
        return np.broadcast_to(2.0 / activation_time + 2.0 / deactivation_time, (len(self.muscles),)).copy()

    def guess_from(self, outputs: dict) -> dict:
        """Scaled variable values (size, K) from a previous solution's outputs."""
        if self.activation == "dynamics":
            guess = {"activation": np.clip(outputs[f"{self.name}_activation"], 0.0, 1.0)}
            if f"{self.name}_excitation" in outputs:
                guess["excitation"] = np.clip(outputs[f"{self.name}_excitation"], 0.0, 1.0)
                rate = np.array(activation_derivative(guess["activation"], guess["excitation"], *self.time_constants))
                bound = self._rate_bound[:, None]
                guess["activation_rate"] = np.clip(rate, -bound, bound)
            if self.compliant and f"{self.name}_tendon_force" in outputs:
                guess["tendon_force"] = np.clip(outputs[f"{self.name}_tendon_force"]
                                                / self.max_force[list(self.compliant), None], 0.0, 5.0)
            return guess
        block = self.variables()[0]
        force = outputs[f"{self.name}_force"]
        return {"f_norm": np.clip(force / self.max_force[:, None], block.lower[:, None], block.upper[:, None])}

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
            active = active_force_length(l_norm, m.active_force_width_scale) * force_velocity(v_norm)
            passive = 0.0 if m.ignore_passive_fiber_force else passive_force_length(l_norm, m.passive_fiber_strain)
            n_max[i] = m.max_isometric_force * (active + passive) * cos_a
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
        passive = 0.0
        if self.zero_activation_force:       # P_i: the force at zero activation (rigid tendons)
            passive = ca.vertcat(*[0.0 if i in self.compliant else
                                   passive_force(m, lengths[i], lengthening[i], True, self.damping)
                                   for i, m in enumerate(self.muscles)])
        if self.activation == "dynamics":
            activation = u["activation"]
            force = activation * n_max + passive
            # da/dt is a variable held to De Groote's dynamics by a path constraint (in units of 0.01 s), so the
            # collocation defects stay linear in it: SVJ Hermite–Simpson N = 40/60/75 took 114/142/161
            # iterations this way against 155/180/201 with the expression inside the defects.
            rate = u["activation_rate"]
            if self.excitation == "eliminated":
                # da/dt increases with e, so 0 <= e <= 1 is exactly da/dt between its values at e = 0 and e = 1:
                # no excitation variables, no tanh switch in an equality (SVJ: a quarter fewer iterations)
                zeros, ones = ca.SX.zeros(n), ca.SX.ones(n)
                low = activation_derivative(activation, zeros, *self.time_constants)
                high = activation_derivative(activation, ones, *self.time_constants)
                out_rows.append(rows("activation rate bounds", RATE_ROW_SCALE * ca.vertcat(low - rate, rate - high),
                                     [f"activation rate {m} {side}" for side in ("above e=0", "below e=1")
                                      for m in self.names]))
                excitation = excitation_from_rate(activation, rate, *self.time_constants)
            else:
                excitation = u["excitation"]
                out_rows.append(rows("activation dynamics", RATE_ROW_SCALE * (rate - activation_derivative(
                    activation, excitation, *self.time_constants)), [f"activation rate {m}" for m in self.names],
                    0.0, 0.0))
            derivatives["activation"] = rate
            extra.append(PointOutput(f"{self.name}_excitation", excitation, "1", ["muscle"], (n,), self.names,
                                     "neural excitation e_i (control)" if self.excitation == "variable" else
                                     "neural excitation e_i (from a and da/dt)", in_nlp=self.excitation == "variable"))
            if self.compliant:
                force, n_max = self._compliant(inputs, u, lengths, lengthening, force, n_max, out_rows, derivatives,
                                               extra, fibers)
        else:
            force = u["f_norm"] * max_force
            activation = u["f_norm"] if self.strength == "constant" else (force - passive) / n_max
            if self.strength != "constant":
                out_rows.append(rows("muscle strength", (force - n_max - passive) / max_force,
                                     [f"strength {m}" for m in self.names]))
            if self.zero_activation_force:
                out_rows.append(rows("muscle passive force", (passive - force) / max_force,
                                     [f"passive {m}" for m in self.names]))
        for i in range(n):
            if fibers[2][i] is None:         # rigid tendon: the fibre carries f_i / cos(alpha), P_i / cos(alpha) passively
                fibers[2][i] = force[i] / rigid[i][2]
                fibers[3][i] = (force[i] - (passive[i] if self.zero_activation_force else 0.0)) / rigid[i][2]
        if self.zero_activation_force:
            n_max = n_max + passive
        outputs = [
            PointOutput(f"{self.name}_force", force, "N", ["muscle"], (n,), self.names, "muscle force f_i"),
            PointOutput(f"{self.name}_strength", n_max if isinstance(n_max, ca.SX) else ca.SX(n_max), "N",
                        ["muscle"], (n,), self.names, "muscle strength N_i, the upper bound of f_i (passive force included)"),
            PointOutput(f"{self.name}_activation", activation, "1", ["muscle"], (n,), self.names,
                        "activation: f_i / N_i (force over strength), (f_i - P_i) / (N_i - P_i) with a passive force",
                        in_nlp=True),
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


def _read_muscle_keys(table, where) -> dict:
    """The strength adjustments of the element table or of one ``muscle.NAME`` table (None where absent)."""
    return {"max_isometric_force_scale": table.number("max_isometric_force_scale", None, low=1e-3, high=1e3),
            "active_force_width_scale": table.number("active_force_width_scale", None, low=0.1, high=10.0),
            "passive_fiber_force": table.boolean("passive_fiber_force", None) if where else None}


def _muscle_overrides(table, element_keys: dict) -> dict:
    """``[forces.NAME.muscle.MUSCLE]`` tables: per-muscle max_isometric_force_scale, active_force_width_scale,
    passive_fiber_force (checked strictly; muscle names are checked against the model at build)."""
    element_keys.pop("passive_fiber_force")
    sub = table.table("muscle")
    out = {"": element_keys}
    for muscle in sub.data:
        t = sub.table(muscle)
        out[muscle] = _read_muscle_keys(t, muscle)
        t.finish()
    sub.finish()
    return out


def _adjusted(muscles, settings, compliant, problem_file, key) -> list:
    """The model's muscles with the problem's adjustments: forces scaled, width scale replaced (element table
    first, then each muscle's own table), and the passive switch (``ignore_passive_fiber_force``) set: the
    muscle's own table, else the element's ``passive_fiber_force`` (true: the model's switch, false: off), else
    off for rigid tendons (the plain strength model) and the model's for compliant ones."""
    overrides = settings["muscle"]
    names = [m.name for m in muscles]
    for muscle in overrides:
        if muscle and muscle not in names:
            raise UserError(f"unknown muscle {muscle!r}{suggest(muscle, names)}; the model's muscles: "
                            f"{', '.join(names)}", file=problem_file, key=f"{key}.muscle.{muscle}")
    out = []
    element_passive = settings["passive_fiber_force"]
    for i, m in enumerate(muscles):
        if element_passive is False or (element_passive is None and i not in compliant):
            m = replace(m, ignore_passive_fiber_force=True)
        own = overrides.get(m.name, {})
        chosen = {k: own[k] if own.get(k) is not None else overrides[""].get(k)
                  for k in ("max_isometric_force_scale", "active_force_width_scale", "passive_fiber_force")}
        changes = {}
        if chosen["max_isometric_force_scale"] is not None:
            changes["max_isometric_force"] = m.max_isometric_force * chosen["max_isometric_force_scale"]
        if chosen["active_force_width_scale"] is not None:
            changes["active_force_width_scale"] = chosen["active_force_width_scale"]
        if chosen["passive_fiber_force"] is not None:
            changes["ignore_passive_fiber_force"] = not chosen["passive_fiber_force"]
        out.append(replace(m, **changes))
    return out


def _check_eliminable(names, constants, problem_file, key):
    """excitation = "eliminated" is exact only where da/dt increases with e: raise for a muscle where not."""
    activation_time, deactivation_time = (np.broadcast_to(np.asarray(t, float).ravel(), (len(names),))
                                          for t in constants[:2])
    for name, t_act, t_deact in zip(names, activation_time, deactivation_time):
        if not increases_with_excitation(t_act, t_deact, constants[2]):
            raise UserError(f"muscle {name!r}: with activation time {t_act:g} s, deactivation time {t_deact:g} s and "
                            f"smoothing {constants[2]:g}, da/dt does not increase with the excitation everywhere, so "
                            'the excitations cannot be eliminated: use excitation = "variable" or a smaller smoothing',
                            file=problem_file, key=key)


def _per_muscle(value, model_values: list):
    """A time constant: the problem's (one for all) or each muscle's own from the model."""
    if value is not None:
        return value
    return model_values[0] if len(set(model_values)) == 1 else ca.DM(model_values)
