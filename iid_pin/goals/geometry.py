"""Smooth distances between points, segments, spheres, capsules, planes and boxes, written in CasADi so IPOPT
gets exact first and second derivatives. Every function takes 3-vectors (SX, MX or DM columns) and the
smoothing widths in metres; with smoothing → 0 each tends to the exact Euclidean distance.

Segment-to-segment: the closest points by clamping (Ericson 2005, Real-Time Collision Detection §5.1.9):
s from the lines' closest points, t = clamp of the best t for that s, s = clamp of the best s for that t,
with clamp(x) to [0, 1] replaced by a smooth clamp. For parallel segments the first s is arbitrary and the
two projections still land on a closest pair. Box: the signed distance of a point (outside: Euclidean
distance to the box, inside: minus the depth), with max(·, 0), |·| and max of three smoothed.
"""

import casadi as ca

CLAMP_WIDTH = 1e-4       # of the smooth clamp, in units of the segment parameter (0..1)
NORM_WIDTH = 1e-6        # m: sqrt(|d|² + w²) keeps the distance smooth where two primitives touch
PARALLEL = 1e-6          # sin² of the angle below which two segments count as parallel (no division by 0)


def smooth_clamp(x, width: float = CLAMP_WIDTH):
    """≈ min(max(x, 0), 1): ½ (1 + √(x² + w²) − √((x − 1)² + w²)); within w/2 of the clamp everywhere."""
    return 0.5 * (1.0 + ca.sqrt(x**2 + width**2) - ca.sqrt((x - 1.0) ** 2 + width**2))


def smooth_max0(x, width: float):
    """≈ max(x, 0): ½ (x + √(x² + w²))."""
    return 0.5 * (x + ca.sqrt(x**2 + width**2))


def smooth_norm(d, width: float = NORM_WIDTH):
    """√(|d|² + w²)."""
    return ca.sqrt(ca.sumsqr(d) + width**2)


def point_segment(p, a, b, width: float = CLAMP_WIDTH):
    """Distance from point p to the segment a–b (a ≠ b)."""
    d = b - a
    s = smooth_clamp(ca.dot(p - a, d) / ca.dot(d, d), width)
    return smooth_norm(p - (a + s * d))


def segment_segment(p0, p1, q0, q1, width: float = CLAMP_WIDTH):
    """Distance between the segments p0–p1 and q0–q1 (neither of zero length)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = ca.dot(d1, d1), ca.dot(d2, d2)
    b, c, f = ca.dot(d1, d2), ca.dot(d1, r), ca.dot(d2, r)
    # the lines' closest point on the first; the denominator a e − b² ≥ 0 vanishes for parallel segments
    s = smooth_clamp((b * f - c * e) / (a * e - b**2 + PARALLEL * a * e), width)
    t = smooth_clamp((b * s + f) / e, width)
    s = smooth_clamp((b * t - c) / a, width)
    return smooth_norm(p0 + s * d1 - (q0 + t * d2))


def plane_signed(p, origin, normal):
    """Signed distance of p from the plane through ``origin`` with unit ``normal`` (> 0 on the normal's side)."""
    return ca.dot(p - origin, normal)


def box_signed(p, centre, rotation, half_size, width: float = NORM_WIDTH):
    """Smoothed signed distance of p from the box of ``half_size`` (3) centred at ``centre`` with axes the
    columns of ``rotation`` (3x3): outside |max(|x| − h, 0)|, inside max_i(|x_i| − h_i) (< 0)."""
    x = ca.mtimes(rotation.T, p - centre)
    excess = ca.sqrt(x**2 + width**2) - ca.DM(half_size)          # |x| − h, smoothed
    outside = ca.sqrt(ca.sumsqr(smooth_max0(excess, width)) + width**2)
    deepest = _smooth_max(_smooth_max(excess[0], excess[1], width), excess[2], width)
    return outside - width + _smooth_min0(deepest, width)


def _smooth_max(x, y, width: float):
    return 0.5 * (x + y + ca.sqrt((x - y) ** 2 + width**2))


def _smooth_min0(x, width: float):
    """≈ min(x, 0)."""
    return 0.5 * (x - ca.sqrt(x**2 + width**2))
