"""Muscles stored in the URDF's ``<muscles>`` extension element: loading, path length, strength.

XML format (SI units; point coordinates in the frame of the named link)::

    <muscles>
      <muscle name="vasti" max_isometric_force="10000" optimal_fiber_length="0.1077"
              tendon_slack_length="0.1168" pennation_angle="0.0524" max_contraction_velocity="10"
              source="where the numbers come from" path_note="how the path was approximated (optional)">
        <point link="thigh" xyz="x y z"/>   <!-- origin -->
        <point link="thigh" xyz="x y z"/>   <!-- via points, in order -->
        <point link="shank" xyz="x y z"/>   <!-- insertion -->
      </muscle>
    </muscles>

Optional attributes (written by ``iid-pin import-osim``; absent, they take the defaults of OpenSim's
DeGrooteFregly2016Muscle, see ``OPTIONAL``): ``opensim_type`` (the OpenSim class the parameters come from),
``active_force_width_scale``, ``tendon_strain`` and ``passive_fiber_strain`` (strains at one normalized
force), ``fiber_damping``, ``activation_time_constant``, ``deactivation_time_constant`` (s),
``ignore_passive_fiber_force`` ("true"/"false"). :func:`strength` uses the width scale, :func:`passive_force`
the passive strain, the damping and the switch, the muscles element the time constants (docs/formulation.md).

The strength model is a rigid-tendon Hill model with the DeGroote-Fregly (2016) curves, see
:func:`strength`; the passive fibre force and fibre damping, when a problem asks for them, :func:`passive_force`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError

REQUIRED = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle",
            "max_contraction_velocity")
POSITIVE = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "max_contraction_velocity")
# optional attribute -> default (OpenSim 4.6 DeGrooteFregly2016Muscle's); numbers must be > 0 except fiber_damping >= 0
OPTIONAL = {"opensim_type": "", "active_force_width_scale": 1.0, "tendon_strain": 0.049, "passive_fiber_strain": 0.6,
            "fiber_damping": 0.0, "activation_time_constant": 0.015, "deactivation_time_constant": 0.060,
            "ignore_passive_fiber_force": False}

# De Groote, Kinney, Rao & Fregly 2016, Ann Biomed Eng 44:2922-2936 (Appendix), with the constants as
# implemented in OpenSim 4's DeGrooteFregly2016Muscle, adjusted so that f_L(1) = 1, f_V(0) = 1, f_V(-1) = 0.
# Active force-length: sum of three Gaussian-like terms (b1, b2, b3, b4).
DG_ACTIVE_FL = ((0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
                (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
                (0.1, 1.0, 0.353553390593274, 0.0))
# force-velocity: d1 * asinh(d2 * v + d3) + d4, v = fibre velocity / (vmax * l_opt), > 0 lengthening
DG_FV = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912)
# passive fibre force-length (kPE, e0, minimum normalized fibre length where it is 0)
DG_PASSIVE = (4.0, 0.6, 0.2)

STRENGTH_FLOOR = 1e-3  # lower bound of N_i / F_max (keeps f_i / N_i finite)
STRENGTH_SMOOTHING = 1e-3  # width of the smooth max(., floor)


@dataclass(frozen=True)
class PathPoint:
    """A muscle path point fixed in a link frame (m)."""

    link: str
    position: tuple


@dataclass(frozen=True)
class Muscle:
    """One (lumped) musculotendon unit. Units: N, m, rad, optimal fibre lengths per second."""

    name: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle: float
    max_contraction_velocity: float
    points: tuple
    source: str = ""
    path_note: str = ""
    opensim_type: str = OPTIONAL["opensim_type"]
    active_force_width_scale: float = OPTIONAL["active_force_width_scale"]
    tendon_strain: float = OPTIONAL["tendon_strain"]
    passive_fiber_strain: float = OPTIONAL["passive_fiber_strain"]
    fiber_damping: float = OPTIONAL["fiber_damping"]
    activation_time_constant: float = OPTIONAL["activation_time_constant"]
    deactivation_time_constant: float = OPTIONAL["deactivation_time_constant"]
    ignore_passive_fiber_force: bool = OPTIONAL["ignore_passive_fiber_force"]


def load_muscles(urdf_path: str | Path, model=None) -> list[Muscle]:
    """Parse the ``<muscles>`` element of a URDF. Links are checked against ``model``'s body frames
    (a ``pin.Model``) when given, else against the URDF's ``<link>`` names. Raises UserError naming the
    file and ``muscle <name>`` for unknown links, missing / non-numeric / non-positive values, < 2 points."""
    path = str(urdf_path)
    if not Path(path).is_file():
        raise UserError("model file not found", file=path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UserError(f"not valid XML: {exc}", file=path) from exc
    if model is not None:
        import pinocchio as pin

        links = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    else:
        links = {link.get("name") for link in root.findall("link")}
    node = root.find("muscles")
    if node is None:
        return []
    muscles, seen = [], set()
    for i, m in enumerate(node.findall("muscle")):
        name = m.get("name")
        key = f"muscle {name}" if name else f"muscle #{i + 1}"
        if not name:
            raise UserError("muscle without a name attribute", file=path, key=key)
        if name in seen:
            raise UserError("duplicate muscle name", file=path, key=key)
        seen.add(name)
        values = {}
        for attr in REQUIRED:
            text = m.get(attr)
            if text is None:
                raise UserError(f"missing attribute {attr}", file=path, key=key)
            try:
                value = float(text)
            except ValueError:
                raise UserError(f"{attr}={text!r} is not a number", file=path, key=key) from None
            if not math.isfinite(value):
                raise UserError(f"{attr}={text!r} is not finite", file=path, key=key)
            if attr in POSITIVE and value <= 0.0:
                raise UserError(f"{attr}={text!r} must be > 0", file=path, key=key)
            if attr == "pennation_angle" and not 0.0 <= value < math.pi / 2:
                raise UserError(f"pennation_angle={text!r} must be in [0, pi/2)", file=path, key=key)
            values[attr] = value
        points = []
        for p in m.findall("point"):
            link = p.get("link")
            if link not in links:
                raise UserError(f"point on unknown link {link!r}", file=path, key=key)
            try:
                xyz = tuple(float(t) for t in (p.get("xyz") or "").split())
            except ValueError:
                raise UserError(f"point xyz={p.get('xyz')!r} is not numeric", file=path, key=key) from None
            if len(xyz) != 3 or not all(math.isfinite(t) for t in xyz):
                raise UserError(f"point xyz={p.get('xyz')!r} must be 3 finite numbers", file=path, key=key)
            points.append(PathPoint(link, xyz))
        if len(points) < 2:
            raise UserError("a muscle needs at least 2 points (origin and insertion)", file=path, key=key)
        muscles.append(Muscle(name=name, points=tuple(points), source=m.get("source", ""),
                              path_note=m.get("path_note", ""), **values, **_optional(m, path, key)))
    return muscles


def _optional(m: ET.Element, path: str, key: str) -> dict:
    """The optional attributes present on ``<muscle>`` (see OPTIONAL), checked."""
    out = {}
    for attr, default in OPTIONAL.items():
        text = m.get(attr)
        if text is None:
            continue
        if isinstance(default, str):
            out[attr] = text
        elif isinstance(default, bool):
            if text not in ("true", "false"):
                raise UserError(f"{attr}={text!r} must be true or false", file=path, key=key)
            out[attr] = text == "true"
        else:
            try:
                value = float(text)
            except ValueError:
                raise UserError(f"{attr}={text!r} is not a number", file=path, key=key) from None
            low_ok = attr == "fiber_damping"
            if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not low_ok):
                raise UserError(f"{attr}={text!r} must be finite and {'>=' if low_ok else '>'} 0", file=path, key=key)
            out[attr] = value
    return out


def _cas(x):
    return x if isinstance(x, (ca.SX, ca.MX, ca.DM)) else ca.DM(np.asarray(x, dtype=float))


def path_length(muscle: Muscle, link_pose: Callable) -> ca.SX | ca.DM:
    """Musculotendon length: sum of the straight segments between consecutive path points.
    ``link_pose(link_name) -> (R 3x3, p 3)`` gives the link's world pose (CasADi SX/MX/DM or numpy)."""
    poses = {}
    world = []
    for pt in muscle.points:
        if pt.link not in poses:
            R, p = link_pose(pt.link)
            poses[pt.link] = (_cas(R), ca.reshape(_cas(p), 3, 1))
        R, p = poses[pt.link]
        world.append(ca.mtimes(R, ca.DM(pt.position)) + p)
    total = 0
    for a, b in zip(world[:-1], world[1:]):
        total = total + ca.sqrt(ca.sumsqr(b - a))
    return total


def active_force_length(l_norm, width: float = 1.0):
    """DeGroote-Fregly 2016 normalized active force-length multiplier f_L(l / l_opt) (> 0 everywhere).

    ``width`` (OpenSim's active_force_width_scale) stretches the curve about its peak at 1:
    f_L(1 + (l_norm - 1) / width)."""
    x = l_norm if width == 1.0 else 1.0 + (l_norm - 1.0) / width
    total = 0
    for b1, b2, b3, b4 in DG_ACTIVE_FL:
        total = total + b1 * ca.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
    return total


def force_velocity(v_norm):
    """DeGroote-Fregly 2016 force-velocity multiplier f_V(v / (vmax l_opt)); v > 0 lengthening, f_V(0) = 1."""
    d1, d2, d3, d4 = DG_FV
    x = d2 * v_norm + d3
    return d1 * ca.log(x + ca.sqrt(x**2 + 1)) + d4


def passive_force_length(l_norm, strain: float = DG_PASSIVE[1]):
    """DeGroote-Fregly 2016 passive fibre force-length multiplier (OpenSim form: 0 at 0.2 l_opt, 1 at
    (1 + strain) l_opt; ``strain``: OpenSim's passive_fiber_strain_at_one_norm_force, 0.6 by default)."""
    k_pe, _, l_min = DG_PASSIVE
    e0 = strain
    offset = math.exp(k_pe * (l_min - 1.0) / e0)
    return (ca.exp(k_pe * (l_norm - 1.0) / e0) - offset) / (math.exp(k_pe) - offset)


def fiber_state(muscle: Muscle, l_mt, v_mt):
    """Rigid tendon, constant-thickness pennation: returns (l_fiber, v_fiber, cos_alpha).

    The fibre's projection on the line of action is l_mt - l_ts; the thickness h = l_opt sin(alpha_opt)
    is constant, so l_fiber = sqrt(h^2 + (l_mt - l_ts)^2), cos(alpha) = (l_mt - l_ts) / l_fiber and,
    the tendon being rigid, v_fiber = v_mt cos(alpha).
    """
    h = muscle.optimal_fiber_length * math.sin(muscle.pennation_angle)
    along = l_mt - muscle.tendon_slack_length
    l_fiber = ca.sqrt(h**2 + along**2 + 1e-12)
    cos_a = along / l_fiber
    return l_fiber, v_mt * cos_a, cos_a


def strength(muscle: Muscle, l_mt, v_mt):
    """Muscle strength N_i (N): the most force the muscle can exert at this length and velocity.

    N = F_max * smoothmax(f_L(l_f / l_opt) * f_V(v_f / (vmax l_opt)) * cos(alpha), floor) with the rigid-tendon
    fibre state of :func:`fiber_state` and the DeGroote-Fregly 2016 curves. The smooth maximum
    ``(x + floor + sqrt((x - floor)^2 + eps^2)) / 2`` keeps N smooth and above ``floor * F_max``
    (floor = 1e-3), so that constraints 0 <= f_i <= N_i and criteria in f_i / N_i stay well defined for IPOPT
    when the fibre is far from optimal length, shortening faster than vmax or slack (l_mt < l_ts).
    Works on floats, casadi DM and SX/MX.
    """
    l_fiber, v_fiber, cos_a = fiber_state(muscle, l_mt, v_mt)
    raw = (active_force_length(l_fiber / muscle.optimal_fiber_length, muscle.active_force_width_scale)
           * force_velocity(v_fiber / (muscle.max_contraction_velocity * muscle.optimal_fiber_length)) * cos_a)
    lo, eps = STRENGTH_FLOOR, STRENGTH_SMOOTHING
    return muscle.max_isometric_force * 0.5 * (raw + lo + ca.sqrt((raw - lo) ** 2 + eps**2))


def passive_force(muscle: Muscle, l_mt, v_mt, passive: bool = True, damping: bool = True):
    """The force a rigid-tendon muscle exerts at zero activation (N): F_max (f_PE(l_f / l_opt) + beta v_f /
    (vmax l_opt)) cos(alpha), OpenSim's DeGrooteFregly2016Muscle with its passive_fiber_strain_at_one_norm_force
    and fiber_damping beta (the muscle's ``passive_fiber_strain``, ``fiber_damping``). ``passive``: include
    f_PE (unless the muscle's ``ignore_passive_fiber_force``); ``damping``: include the damping term. Negative
    while a damped fibre shortens."""
    l_fiber, v_fiber, cos_a = fiber_state(muscle, l_mt, v_mt)
    total = 0
    if passive and not muscle.ignore_passive_fiber_force:
        total = total + passive_force_length(l_fiber / muscle.optimal_fiber_length, muscle.passive_fiber_strain)
    if damping and muscle.fiber_damping:
        total = total + muscle.fiber_damping * v_fiber / (muscle.max_contraction_velocity * muscle.optimal_fiber_length)
    return muscle.max_isometric_force * total * cos_a


# Tendon force-length f_T(l̃) = c1 exp(k_T (l̃ − c2)) − c3, k_T from the strain at F_max. De Groote et al. 2016
# published c = (0.2, 0.995, 0.25), which is slightly negative at slack length; OpenSim 4.6's
# DeGrooteFregly2016Muscle uses (0.2, 1, 0.2): zero at l̃ = 1 and one at 1 + strain (read off opensim 4.6:
# f_T(1) = 0, f_T(1.049) = 1, f_T(1.01) = 0.0883). We use OpenSim's, the oracle of our tests.
DG_TENDON = (0.2, 1.0, 0.2)
TENDON_STRAIN = 0.049   # tendon strain at one normalized force (OpenSim's default)


def tendon_stiffness(strain: float = TENDON_STRAIN) -> float:
    """k_T such that f_T(1 + strain) = 1."""
    c1, c2, c3 = DG_TENDON
    return math.log((1.0 + c3) / c1) / (1.0 + strain - c2)


def tendon_force_length(l_norm, strain: float = TENDON_STRAIN):
    """Normalized tendon force at normalized tendon length l_T / l_ts."""
    c1, c2, c3 = DG_TENDON
    return c1 * ca.exp(tendon_stiffness(strain) * (l_norm - c2)) - c3


def compliant_fiber_state(muscle: Muscle, l_mt, v_mt, tendon_force, tendon_force_rate,
                          strain: float = TENDON_STRAIN):
    """Compliant tendon, constant-thickness pennation, tendon force F̃_T as the state and its rate as
    the control (De Groote et al. 2016's implicit form): returns (l_fiber, v_fiber, cos_alpha).

    The tendon length follows from F̃_T by the inverse tendon curve, l_T = l_ts [ln((F̃_T + c3)/c1)/k_T + c2],
    its velocity from the rate, v_T = l_ts Ḟ_T / (k_T (F̃_T + c3)); the fibre takes the rest of the path."""
    c1, c2, c3 = DG_TENDON
    k_t = tendon_stiffness(strain)
    l_tendon = muscle.tendon_slack_length * (ca.log((tendon_force + c3) / c1) / k_t + c2)
    v_tendon = muscle.tendon_slack_length * tendon_force_rate / (k_t * (tendon_force + c3))
    h = muscle.optimal_fiber_length * math.sin(muscle.pennation_angle)
    along = l_mt - l_tendon
    l_fiber = ca.sqrt(h**2 + along**2 + 1e-12)
    cos_a = along / l_fiber
    return l_fiber, (v_mt - v_tendon) * cos_a, cos_a


def equilibrium_residual(muscle: Muscle, l_mt, v_mt, activation, tendon_force, tendon_force_rate,
                         strain: float = TENDON_STRAIN):
    """F̃_T − [a f_L f_V + f_PE] cos α: zero when the fibre and the tendon carry the same force
    (normalized by F_max; passive fibre force included unless the muscle ignores it, no fibre damping, the
    muscle's width scale and passive strain)."""
    l_fiber, v_fiber, cos_a = compliant_fiber_state(muscle, l_mt, v_mt, tendon_force, tendon_force_rate, strain)
    l_norm = l_fiber / muscle.optimal_fiber_length
    v_norm = v_fiber / (muscle.max_contraction_velocity * muscle.optimal_fiber_length)
    fiber = activation * active_force_length(l_norm, muscle.active_force_width_scale) * force_velocity(v_norm)
    if not muscle.ignore_passive_fiber_force:
        fiber = fiber + passive_force_length(l_norm, muscle.passive_fiber_strain)
    return tendon_force - fiber * cos_a
