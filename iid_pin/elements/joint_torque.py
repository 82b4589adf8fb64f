"""Joint-torque actuators with the strength of a real joint: per joint a torque in each direction, bounded by a
maximum that depends on the joint angle and angular velocity.

The strength surface is Anderson, Madigan & Nussbaum (2007, J Biomech 40:3105-3113): their active-torque form
with the coefficients of their Table 3 (hip, knee, ankle; extension and flexion; men and women of three age groups):

    T(θ, ω) = c1 m g h · cos(c2 (θ − c3)) · f(ω)
    f(ω) = (2 c4 c5 + ω (c5 − 3 c4)) / (2 c4 c5 + ω (2 c5 − 4 c4))                     ω ≥ 0 (concentric)
    f(ω) = (1 − c6 ω) (2 c4 c5 − ω (c5 − 3 c4)) / (2 c4 c5 − ω (2 c5 − 4 c4))          ω < 0 (eccentric)

with m g h the subject's weight times height (c1 is normalized by it), θ the joint angle in Anderson's convention
(hip and knee flexion and ankle dorsiflexion positive, 0 at the anatomical position), c3 the angle of the
largest torque, π/c2 the width of the active range, c4 and c5 the concentric speeds (rad/s) at 75 % and 50 % of
the isometric torque, and ω the speed in the torque's own direction (positive when it shortens). The cosine
and f are kept positive by a smooth positive part and the kink of f at ω = 0 is rounded over ``smoothing``
rad/s, so the limits are smooth for IPOPT.

In the model's signs (OpenSim's: hip flexion > 0, knee flexion < 0, ankle dorsiflexion > 0) θ = s q with s = +1
for hip and ankle and −1 for the knee, so the knee's extension torque is the positive generalized force.
Each joint carries two torques, τ⁺ ≥ 0 (increasing q) and τ⁻ ≥ 0, with τ± ≤ T±(q, q̇); the generalized
force is τ⁺ − τ⁻. The cost (weight · mean over time) is Σ (τ±/T±_max)², T_max the isometric peak c1 m g h.

With ``dynamics = "rate"`` the torques are states, u± = τ±/T±_max collocated with their rates r± = u̇± as
controls, |r±| ≤ 1/``rise_time`` (an activation-like limit: no torque rises from 0 to its isometric peak faster
than rise_time), and ``rate_weight`` adds rate_weight · Σ (rise_time · r±)² to the cost (a torque-rate cost).
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.base.toml_reader import Table, suggest
from iid_pin.elements.base import PointContribution, PointOutput, PointVariables, rows

# Anderson et al. 2007, Table 3 (means): (c1, c2, c3, c4, c5, c6) by joint, direction, sex and age group.
# c1 in N m / (N m) (torque over weight × height), c2 1/rad, c3 rad, c4 and c5 rad/s, c6 s/rad.
ANDERSON_2007 = {
    ("hip", "extension", "male", "18-25"): (0.161, 0.958, 0.932, 1.578, 3.19, 0.242),
    ("hip", "extension", "female", "18-25"): (0.181, 0.697, 1.242, 1.567, 3.164, 0.164),
    ("hip", "extension", "male", "55-65"): (0.171, 0.922, 1.176, 1.601, 3.236, 0.32),
    ("hip", "extension", "female", "55-65"): (0.14, 0.83, 1.241, 1.444, 2.919, 0.317),
    ("hip", "extension", "male", "over_65"): (0.144, 0.896, 1.125, 1.561, 3.152, 0.477),
    ("hip", "extension", "female", "over_65"): (0.138, 0.707, 1.542, 1.613, 3.256, 0.36),
    ("hip", "flexion", "male", "18-25"): (0.113, 0.738, -0.214, 2.095, 4.267, 0.218),
    ("hip", "flexion", "female", "18-25"): (0.127, 0.65, -0.35, 2.136, 4.349, 0.156),
    ("hip", "flexion", "male", "55-65"): (0.107, 0.712, -0.192, 2.038, 4.145, 0.206),
    ("hip", "flexion", "female", "55-65"): (0.091, 0.812, -0.196, 2.145, 4.366, 0.186),
    ("hip", "flexion", "male", "over_65"): (0.101, 0.762, -0.269, 1.875, 3.819, 0.296),
    ("hip", "flexion", "female", "over_65"): (0.081, 0.625, -0.422, 2.084, 4.245, 0.196),
    ("knee", "extension", "male", "18-25"): (0.163, 1.258, 1.133, 1.517, 3.952, 0.095),
    ("knee", "extension", "female", "18-25"): (0.159, 1.187, 1.274, 1.393, 3.623, 0.173),
    ("knee", "extension", "male", "55-65"): (0.156, 1.225, 1.173, 1.518, 3.954, 0.266),
    ("knee", "extension", "female", "55-65"): (0.128, 1.286, 1.141, 1.332, 3.469, 0.233),
    ("knee", "extension", "male", "over_65"): (0.137, 1.31, 1.067, 1.141, 3.152, 0.386),
    ("knee", "extension", "female", "over_65"): (0.124, 1.347, 1.14, 1.066, 2.855, 0.464),
    ("knee", "flexion", "male", "18-25"): (0.087, 0.869, 0.522, 2.008, 5.233, 0.304),
    ("knee", "flexion", "female", "18-25"): (0.08, 0.873, 0.635, 1.698, 4.412, 0.175),
    ("knee", "flexion", "male", "55-65"): (0.081, 0.986, 0.523, 1.83, 4.777, 0.23),
    ("knee", "flexion", "female", "55-65"): (0.06, 0.967, 0.402, 1.693, 4.41, 0.349),
    ("knee", "flexion", "male", "over_65"): (0.069, 0.838, 0.437, 1.718, 4.476, 0.414),
    ("knee", "flexion", "female", "over_65"): (0.06, 0.897, 0.445, 1.121, 2.922, 0.389),
    ("ankle", "extension", "male", "18-25"): (0.095, 1.391, 0.408, 0.987, 3.558, 0.295),
    ("ankle", "extension", "female", "18-25"): (0.104, 1.399, 0.424, 0.862, 3.109, 0.189),
    ("ankle", "extension", "male", "55-65"): (0.114, 1.444, 0.551, 0.593, 2.128, 0.35),
    ("ankle", "extension", "female", "55-65"): (0.093, 1.504, 0.381, 0.86, 3.126, 0.349),
    ("ankle", "extension", "male", "over_65"): (0.106, 1.465, 0.498, 0.49, 1.767, 0.571),
    ("ankle", "extension", "female", "over_65"): (0.125, 1.299, 0.58, 0.587, 1.819, 0.348),
    ("ankle", "flexion", "male", "18-25"): (0.033, 1.51, -0.187, 0.699, 1.94, 0.828),
    ("ankle", "flexion", "female", "18-25"): (0.027, 1.079, -0.302, 0.864, 2.399, 0.771),
    ("ankle", "flexion", "male", "55-65"): (0.028, 1.293, -0.284, 0.634, 1.759, 0.999),
    ("ankle", "flexion", "female", "55-65"): (0.024, 1.308, -0.254, 0.596, 1.654, 1.006),
    ("ankle", "flexion", "male", "over_65"): (0.029, 1.419, -0.174, 0.561, 1.558, 1.198),
    ("ankle", "flexion", "female", "over_65"): (0.022, 1.096, -0.369, 0.458, 1.242, 1.401),
}
ANATOMY_SIGN = {"hip": 1.0, "knee": -1.0, "ankle": 1.0}   # θ (Anderson) = sign · q (OpenSim)
SEXES = ("male", "female")
DYNAMICS = ("none", "rate")
AGES = ("18-25", "55-65", "over_65")
EPS_SHAPE = 1e-3      # smooth positive part of the cosine and of f (dimensionless)


@dataclass(frozen=True)
class Surface:
    """One direction's strength: peak (N m, scale included) and the shape (c2..c6), in the angle θ = sign · q."""

    peak: float
    c2: float
    c3: float
    c4: float
    c5: float
    c6: float
    sign: float
    direction: float    # +1: the torque increases q; −1: it decreases q


@dataclass(frozen=True)
class JointStrength:
    joint: str
    index: int          # in v
    q_index: int        # in q
    positive: Surface
    negative: Surface


def smooth_positive(x, eps: float):
    """½ (x + √(x² + ε²)): max(x, 0) rounded over ε."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def _hyperbola(c4, c5, w):
    return (2 * c4 * c5 + w * (c5 - 3 * c4)) / (2 * c4 * c5 + w * (2 * c5 - 4 * c4))


def velocity_factor(c4, c5, c6, omega, smoothing: float):
    """f(ω) of Anderson et al. 2007 (concentric ω > 0), its kink at 0 rounded over ``smoothing`` rad/s."""
    # the rounded max(ω, 0), shifted so that both parts are exactly 0 at ω = 0 (f(0) = 1)
    concentric = smooth_positive(omega, smoothing) - 0.5 * smoothing if smoothing > 0 else ca.fmax(omega, 0)
    eccentric = omega - concentric          # ≤ ε/2
    return _hyperbola(c4, c5, concentric) * (1 - c6 * eccentric) * _hyperbola(c4, c5, -eccentric)


def strength(surface: Surface, q, v, smoothing: float = 0.02):
    """T(q, q̇) ≥ 0 (N m) of one direction of a joint; floats, DM or SX."""
    theta = surface.sign * q
    omega = surface.direction * v
    angle = smooth_positive(ca.cos(surface.c2 * (theta - surface.c3)), EPS_SHAPE)
    speed = smooth_positive(velocity_factor(surface.c4, surface.c5, surface.c6, omega, smoothing), EPS_SHAPE)
    return surface.peak * angle * speed


def anatomy_of(joint: str) -> str | None:
    """hip, knee or ankle from an OpenSim coordinate name (hip_flexion_r, knee_angle, ankle_angle_l ...)."""
    for name in ANATOMY_SIGN:
        if joint.startswith(name):
            return name
    return None


@dataclass
class JointTorque:
    """Bounded joint torques τ⁺, τ⁻ per joint: variables u± = τ±/T±_max in [0, 3], rows u± ≤ T±(q, q̇)/T±_max."""

    name: str
    joints: tuple
    weight: float
    smoothing: float
    dynamics: str = "none"
    rise_time: float = 0.05
    rate_weight: float = 0.0
    kind: str = "joint_torque"

    @property
    def instant_forces(self) -> bool:
        """Torques set point by point (no dynamics) may change at once between points."""
        return self.dynamics == "none"

    @staticmethod
    def read(table) -> dict:
        """The element's settings (checked strictly); joints are resolved against the model in build."""
        settings = {"height": table.number("height", None, low=0.0), "mass": table.number("mass", None, low=0.0),
                    "sex": table.string("sex", "male", choices=SEXES),
                    "age": table.string("age", "18-25", choices=AGES),
                    "scale": table.number("scale", 1.0, low=0.0),
                    "weight": table.number("weight", 1.0, low=0.0),
                    "smoothing": table.number("smoothing", 0.02, low=0.0),
                    "dynamics": table.string("dynamics", "none", choices=DYNAMICS),
                    "rise_time": table.number("rise_time", 0.05, low=1e-3, high=10.0),
                    "rate_weight": table.number("rate_weight", 0.0, low=0.0)}
        if settings["dynamics"] == "none":
            for name in ("rise_time", "rate_weight"):
                if table.has(name):
                    raise table.error(name, 'applies with dynamics = "rate" only')
        for name in ("height", "mass"):
            if settings[name] is not None and settings[name] <= 0:
                raise table.error(name, f"must be > 0, got {settings[name]!r}")
        raw = table.raw("joints", None, required=True)
        if isinstance(raw, list):
            names = table.string_list("joints")
            if not names or len(set(names)) != len(names):
                raise table.error("joints", f"must list each joint once, got {names!r}")
            settings["joints"] = {j: {} for j in names}
            return settings
        if not isinstance(raw, dict) or not raw:
            raise table.error("joints", f"must be a list of joint names or a table of joints, got {raw!r}")
        sub = table.table("joints")
        settings["joints"] = {}
        for joint in raw:
            t = sub.table(joint)
            own = {"anatomy": t.string("anatomy", None, choices=tuple(ANATOMY_SIGN)),
                   "scale": t.number("scale", None, low=0.0),
                   "positive": _surface_numbers(t, "positive"), "negative": _surface_numbers(t, "negative")}
            if (own["positive"] is None) != (own["negative"] is None):
                raise t.error("positive" if own["positive"] is None else "negative",
                              "give both positive and negative, or neither (published data)")
            if own["positive"] is not None and own["anatomy"] is not None:
                raise t.error("anatomy", "is for published data; own positive/negative numbers are in q")
            t.finish()
            settings["joints"][joint] = own
        sub.finish()
        return settings

    @classmethod
    def build(cls, name, settings, model, key):
        pin_model = model.sym.model
        mass = settings["mass"] if settings["mass"] is not None else model.body_weight / model.gravity
        strengths = []
        for joint, own in settings["joints"].items():
            index = model.joint_index(joint, f"{key}.joints")
            q_index = pin_model.joints[pin_model.getJointId(joint)].idx_q
            scale = settings["scale"] if own.get("scale") is None else own["scale"]
            if own.get("positive") is not None:
                pos, neg = (_own_surface(own[d], sign, scale, model, f"{key}.joints.{joint}.{d}")
                            for d, sign in (("positive", 1.0), ("negative", -1.0)))
            else:
                anatomy = own.get("anatomy") or anatomy_of(joint)
                if anatomy is None:
                    raise UserError(f"joint {joint!r} has no published strength data (Anderson et al. 2007 has "
                                    f"{', '.join(ANATOMY_SIGN)}){suggest(joint, ANATOMY_SIGN)}: give anatomy, or "
                                    "positive and negative = [T0 (N m), c2, c3, c4, c5, c6]",
                                    file=model.problem_file, key=f"{key}.joints.{joint}")
                if settings["height"] is None:
                    raise UserError("is required with published strength data (c1 is per weight × height, m)",
                                    file=model.problem_file, key=f"{key}.height")
                weight_height = mass * model.gravity * settings["height"] * scale
                pos, neg = (_published(anatomy, d, settings["sex"], settings["age"], weight_height)
                            for d in (1.0, -1.0))
            strengths.append(JointStrength(joint, index, q_index, pos, neg))
        return cls(name, tuple(strengths), settings["weight"], settings["smoothing"], settings["dynamics"],
                   settings["rise_time"], settings["rate_weight"])

    @property
    def joint_names(self) -> list:
        return [s.joint for s in self.joints]

    def variables(self) -> list:
        n = len(self.joints)
        labels = [f"{s.joint}_{d}" for s in self.joints for d in ("positive", "negative")]
        blocks = [PointVariables("u", np.zeros(2 * n), np.full(2 * n, 3.0), np.full(2 * n, 0.1), labels)]
        if self.dynamics == "rate":
            bound = np.full(2 * n, 1.0 / self.rise_time)
            blocks.append(PointVariables("rate", -bound, bound, np.zeros(2 * n), labels))
        return blocks

    def guess_from(self, outputs: dict) -> dict:
        return {}

    def point(self, inputs, u: dict) -> PointContribution:
        nv = inputs.v.shape[0]
        tau = ca.SX(nv, 1)
        torques, limits, excess = [], [], []
        for k, s in enumerate(self.joints):
            up, un = u["u"][2 * k], u["u"][2 * k + 1]
            q, v = inputs.q[s.q_index], inputs.v[s.index]
            tp, tn = strength(s.positive, q, v, self.smoothing), strength(s.negative, q, v, self.smoothing)
            torque = up * s.positive.peak - un * s.negative.peak
            tau[s.index] = tau[s.index] + torque
            torques.append(torque)
            limits += [tp, tn]
            excess += [up - tp / s.positive.peak, un - tn / s.negative.peak]
        names = self.joint_names
        labels = [f"{j}_{d}_limit" for j in names for d in ("positive", "negative")]
        outputs = [
            PointOutput(f"{self.name}_torque", ca.vertcat(*torques), "N m", ["joint"], (len(names),), names,
                        "joint torque τ⁺ − τ⁻ (generalized force on the joint)"),
            PointOutput(f"{self.name}_limit", ca.vertcat(*limits), "N m", ["limit"], (2 * len(names),),
                        [f"{j}_{d}" for j in names for d in ("positive", "negative")],
                        "strength T±(q, q̇) of each joint and direction (Anderson et al. 2007 form)"),
        ]
        cost, derivatives = ca.sumsqr(u["u"]), {}
        if self.dynamics == "rate":
            derivatives["u"] = u["rate"]
            cost = cost + self.rate_weight * ca.sumsqr(self.rise_time * u["rate"])
        return PointContribution(tau, [rows("strength", excess, labels)], outputs, cost=cost, derivatives=derivatives)


def _published(anatomy: str, direction: float, sex: str, age: str, weight_height: float) -> Surface:
    """The Table 3 surface of a joint's direction in the generalized sense (+1 increases q)."""
    sign = ANATOMY_SIGN[anatomy]
    # an Anderson flexion torque increases θ = sign · q, so it is the positive generalized torque when sign > 0
    which = "flexion" if direction * sign > 0 else "extension"
    c1, c2, c3, c4, c5, c6 = ANDERSON_2007[(anatomy, which, sex, age)]
    return Surface(c1 * weight_height, c2, c3, c4, c5, c6, sign, direction)


def _own_surface(numbers, direction: float, scale: float, model, key: str) -> Surface:
    t0, c2, c3, c4, c5, c6 = numbers
    if t0 <= 0 or c2 < 0 or c4 <= 0 or c5 <= c4 or 2 * c5 - 4 * c4 < 0 or c6 < 0:
        raise UserError("needs T0 > 0, c2 ≥ 0, 0 < c4 < c5 with 2 c5 ≥ 4 c4 (f stays finite) and c6 ≥ 0, got "
                        f"{list(numbers)!r}", file=model.problem_file, key=key)
    return Surface(t0 * scale, c2, c3, c4, c5, c6, 1.0, direction)


def _surface_numbers(table: Table, name: str):
    """[T0 (N m), c2 (1/rad), c3 (rad, in q), c4, c5 (rad/s), c6 (s/rad)], or None when absent."""
    value = table.raw(name, None)
    if value is None:
        return None
    if (not isinstance(value, list) or len(value) != 6
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        raise table.error(name, f"must be a list of 6 numbers [T0, c2, c3, c4, c5, c6], got {value!r}")
    return tuple(float(x) for x in value)
