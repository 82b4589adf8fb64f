"""Passive joint moments: the ligaments, capsules and other tissue that resist a joint bent towards the end
of its range, and the joint's viscous damping.

Per joint, in the form of Falisse et al. (2019, J R Soc Interface 16:20190402; their PredSim code, after
Anderson & Pandy 1999, Comput Methods Biomech Biomed Engin 2:201):

    M(q, q̇) = k1 exp(k2 (q − θ2)) + k3 exp(k4 (q − θ1)) − d q̇

with θ1 < θ2 the lower and upper ends of the passive range (rad), k1 < 0 < k2 the upper-limit moment (it
grows past θ2 and pushes q down), k3 > 0 > k4 the lower-limit one, and d the damping (N m s/rad, 0.1 for
every joint in Falisse et al.). The signs are OpenSim's coordinate signs, which our models keep (knee
flexion < 0, ankle dorsiflexion > 0, hip flexion > 0, lumbar extension > 0), so the published numbers apply
as they are. M is a generalized force on q (N m about the joint axis), whatever the direction of the chain.
"""

from dataclasses import dataclass

import casadi as ca

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import Table, suggest
from iid_pin.elements.base import PointContribution, PointOutput

# (k1, k2, k3, k4), (θ1, θ2) per joint, Falisse et al. 2019 (PredSim's PassiveMomentsData), OpenSim signs.
PUBLISHED = {
    "hip_flexion": ((-2.44, 5.05, 1.51, -21.88), (-0.6981, 1.81)),
    "knee_angle": ((-6.09, 33.94, 11.03, -11.33), (-2.4, 0.13)),
    "ankle_angle": ((-2.03, 38.11, 0.18, -12.12), (-0.74, 0.52)),
    "lumbar_extension": ((-0.35, 30.72, 0.25, -20.36), (-0.5235987755982988, 0.17)),
}
DAMPING = 0.1   # N m s/rad, Falisse et al. 2019 (every joint)
# Joints with a linear passive moment −K q − d q̇ instead (stiffness K N m/rad, damping d N m s/rad), per foot:
# the MTP of Falisse, Afschrift & De Groote 2022 (PLOS ONE 17:e0256311; PredSim's "2022paper" MTP settings).
LINEAR = {"mtp_angle": (25.0, 2.0)}
SIDES = ("_r", "_l")


def published(joint: str):
    """The published (k, θ) of a joint by its OpenSim name (``_r``/``_l`` sides included), or None."""
    base = joint[:-2] if joint.endswith(SIDES) else joint
    return PUBLISHED.get(joint, PUBLISHED.get(base))


def published_linear(joint: str):
    """The published linear (stiffness, damping) of a joint (``_r``/``_l`` sides included), or None."""
    base = joint[:-2] if joint.endswith(SIDES) else joint
    return LINEAR.get(joint, LINEAR.get(base))


def limit_moment(q, k, theta):
    """k1 exp(k2 (q − θ2)) + k3 exp(k4 (q − θ1)) (N m): the double-exponential joint-limit moment."""
    k1, k2, k3, k4 = k
    return k1 * ca.exp(k2 * (q - theta[1])) + k3 * ca.exp(k4 * (q - theta[0]))


def passive_moment(q, v, k, theta, damping: float = DAMPING, scale: float = 1.0):
    """scale · (limit moment − damping · q̇) (N m); floats, DM or SX."""
    return scale * (limit_moment(q, k, theta) - damping * v)


@dataclass(frozen=True)
class JointLaw:
    """One joint's passive moment: coefficients, damping and scale."""

    joint: str
    index: int          # in v (and the generalized force)
    q_index: int        # in q
    k: tuple
    theta: tuple
    damping: float
    scale: float
    stiffness: float = 0.0   # N m/rad: a linear spring −stiffness · q (rest at q = 0) instead of the limit moments


@dataclass
class PassiveJoint:
    """A passive moment on each chosen joint; no variables, no rows."""

    name: str
    laws: tuple
    kind: str = "passive_joint"

    @staticmethod
    def read(table) -> dict:
        """``joints``: a list of joint names, or a table joint -> {k, theta, damping, scale} (each key optional
        where a published set exists); absent: every joint of the model with a published set. ``damping``
        (N m s/rad) and ``scale`` apply to every joint without its own."""
        settings = {"damping": table.number("damping", DAMPING, low=0.0),
                    "scale": table.number("scale", 1.0, low=0.0), "joints": None}
        raw = table.raw("joints", None)
        if raw is None:
            return settings
        if isinstance(raw, list):
            names = table.string_list("joints")
            if len(set(names)) != len(names):
                raise table.error("joints", f"lists a joint twice: {names!r}")
            settings["joints"] = {j: {} for j in names}
            return settings
        if not isinstance(raw, dict):
            raise table.error("joints", f"must be a list of joint names or a table of joints, got {raw!r}")
        sub = table.table("joints")
        settings["joints"] = {}
        for joint in raw:
            t = sub.table(joint)
            own = {"k": _numbers(t, "k", 4), "theta": _numbers(t, "theta", 2),
                   "damping": t.number("damping", None, low=0.0), "scale": t.number("scale", None, low=0.0)}
            if own["theta"] and not own["theta"][0] < own["theta"][1]:
                raise t.error("theta", "must be [lower, upper] with lower < upper (rad)")
            t.finish()
            settings["joints"][joint] = own
        sub.finish()
        return settings

    @classmethod
    def build(cls, name, settings, model, key):
        chosen = settings["joints"]
        if chosen is None:
            chosen = {j: {} for j in model.joint_names if published(j) is not None or published_linear(j) is not None}
            if not chosen:
                raise UserError("no joint of the model has published passive-moment coefficients "
                                f"(known: {', '.join(PUBLISHED)}, with _r/_l sides): list the joints with k and "
                                "theta", file=model.problem_file, key=f"{key}.joints")
        laws = []
        for joint, own in chosen.items():
            index = model.joint_index(joint, f"{key}.joints")
            pin_model = model.sym.model
            q_index = pin_model.joints[pin_model.getJointId(joint)].idx_q
            linear = published_linear(joint)
            if linear is not None and not own.get("k"):
                damping, scale = own.get("damping"), own.get("scale")
                laws.append(JointLaw(joint, index, q_index, None, None, linear[1] if damping is None else damping,
                                     settings["scale"] if scale is None else scale, linear[0]))
                continue
            default = published(joint)
            k, theta = own.get("k") or (default and default[0]), own.get("theta") or (default and default[1])
            if not k or not theta:
                raise UserError(f"joint {joint!r} has no published passive-moment coefficients"
                                f"{suggest(joint, PUBLISHED)}: give both k = [k1, k2, k3, k4] and "
                                "theta = [lower, upper]", file=model.problem_file, key=f"{key}.joints.{joint}")
            damping = own.get("damping")
            scale = own.get("scale")
            laws.append(JointLaw(joint, index, q_index, tuple(k), tuple(theta),
                                 settings["damping"] if damping is None else damping,
                                 settings["scale"] if scale is None else scale))
        return cls(name, tuple(laws))

    @property
    def joints(self) -> list:
        return [law.joint for law in self.laws]

    def variables(self) -> list:
        return []

    def guess_from(self, outputs: dict) -> dict:
        return {}

    def point(self, inputs, u: dict) -> PointContribution:
        nv = inputs.v.shape[0]
        tau = ca.SX(nv, 1)
        moments = []
        for law in self.laws:
            if law.k is None:
                m = law.scale * (-law.stiffness * inputs.q[law.q_index] - law.damping * inputs.v[law.index])
            else:
                m = passive_moment(inputs.q[law.q_index], inputs.v[law.index], law.k, law.theta, law.damping, law.scale)
            tau[law.index] = tau[law.index] + m
            moments.append(m)
        if not moments:
            return PointContribution(tau)
        output = PointOutput(f"{self.name}_moment", ca.vertcat(*moments), "N m", ["joint"], (len(moments),),
                             self.joints, "passive joint moment (limit moments and damping)")
        return PointContribution(tau, [], [output])


def _numbers(table: Table, name: str, n: int):
    """A list of n finite numbers, or None when absent."""
    value = table.raw(name, None)
    if value is None:
        return None
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        raise table.error(name, f"must be a list of {n} numbers, got {value!r}")
    return tuple(float(x) for x in value)
