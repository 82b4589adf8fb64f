"""Transcriptions are exact on the polynomials they should integrate exactly."""

import casadi as ca
import numpy as np
import pytest

from iid_pin.transcription.base import JointBounds, mesh_nodes
from iid_pin.transcription.bspline import basis_matrices, bspline
from iid_pin.transcription.collocation import hermite_simpson, trapezoidal

T_VALUE = 0.7
MESHES = {"uniform": lambda n: None, "graded": lambda n: mesh_nodes(n, 0.6, 4.0)}


def _bounds(n=2):
    return JointBounds(-10 * np.ones(n), 10 * np.ones(n), np.zeros(n), np.ones(n), [f"j{i}" for i in range(n)])


def _poly(t, c):
    """q, v, a of q(t) = Σ c_k t^k."""
    q = sum(ck * t**k for k, ck in enumerate(c))
    v = sum(k * ck * t ** (k - 1) for k, ck in enumerate(c) if k)
    a = sum(k * (k - 1) * ck * t ** (k - 2) for k, ck in enumerate(c) if k > 1)
    return q, v, a


def _defects_at(traj, T, coeffs):
    t = traj.tau * T_VALUE
    rows = [_poly(t, c) for c in coeffs]
    q = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows])
    a = np.array([r[2] for r in rows])
    if traj.name == "hermite_simpson" and traj.w.shape[0] < 3 * q.size:   # accelerations at the nodes only
        a = a[:, ::2]
    f = ca.Function("d", [traj.w, T], [traj.defects])
    w = np.concatenate([q.ravel(order="F"), v.ravel(order="F"), a.ravel(order="F")])
    return np.array(f(w, T_VALUE)).ravel()


@pytest.mark.parametrize("mesh", MESHES)
def test_trapezoidal_exact_for_quadratic_motion_only(mesh):
    T = ca.MX.sym("T")
    traj = trapezoidal(7, _bounds(), T, 0.5, nodes=MESHES[mesh](7))
    assert np.max(np.abs(_defects_at(traj, T, [[0.1, -0.5, 2.0], [1.0, 0.3, -4.0]]))) < 1e-12
    assert np.max(np.abs(_defects_at(traj, T, [[0.0, 0.0, 0.0, 5.0], [0, 0, 0, 1.0]]))) > 1e-4


@pytest.mark.parametrize("mesh", MESHES)
def test_hermite_simpson_exact_for_cubic_motion_only(mesh):
    T = ca.MX.sym("T")
    traj = hermite_simpson(5, _bounds(), T, 0.5, nodes=MESHES[mesh](5))
    assert traj.n_points == 11
    assert np.max(np.abs(_defects_at(traj, T, [[0.1, -0.5, 2.0, 3.0], [1.0, 0.3, -4.0, -1.0]]))) < 1e-12
    assert np.max(np.abs(_defects_at(traj, T, [[0, 0, 0, 0, 0, 40.0], [0, 0, 0, 0, 0, 1.0]]))) > 1e-6


@pytest.mark.parametrize("mesh", MESHES)
def test_hermite_simpson_free_midpoints_exact_for_cubic_motion(mesh):
    """midpoint_acceleration = "free": q, v, a variables at all 2N+1 points, still exact for cubic motion,
    and a midpoint's acceleration is its own variable (not its nodes' mean)."""
    T = ca.MX.sym("T")
    traj = hermite_simpson(5, _bounds(), T, 0.5, nodes=MESHES[mesh](5), midpoint_acceleration="free")
    assert traj.n_points == 11 and traj.w.shape[0] == 3 * 2 * 11
    assert np.max(np.abs(_defects_at(traj, T, [[0.1, -0.5, 2.0, 3.0], [1.0, 0.3, -4.0, -1.0]]))) < 1e-12
    assert np.max(np.abs(_defects_at(traj, T, [[0, 0, 0, 0, 0, 40.0], [0, 0, 0, 0, 0, 1.0]]))) > 1e-6
    w = np.zeros(traj.w.shape[0])
    w[-2 * 11:] = np.arange(2 * 11)            # a, column-major (joint, point)
    a = np.array(ca.Function("a", [traj.w], [traj.a])(w))
    assert np.allclose(a, np.arange(2 * 11).reshape(11, 2).T)


def test_hermite_simpson_midpoint_acceleration_is_interpolated():
    T = ca.MX.sym("T")
    traj = hermite_simpson(3, _bounds(1), T, 0.5)
    f = ca.Function("a", [traj.w], [traj.a])
    w = np.zeros(traj.w.shape[0])
    w[-4:] = [1.0, 3.0, -2.0, 4.0]          # node accelerations
    a = np.array(f(w)).ravel()
    assert np.allclose(a, [1.0, 2.0, 3.0, 0.5, -2.0, 1.0, 4.0])


@pytest.mark.parametrize("mesh", MESHES)
@pytest.mark.parametrize("make", [trapezoidal, hermite_simpson])
def test_quadrature_weights_integrate_polynomials(make, mesh):
    T = ca.MX.sym("T")
    traj = make(6, _bounds(), T, 0.5, nodes=MESHES[mesh](6))
    assert np.isclose(traj.weights.sum(), 1.0)
    assert np.isclose(traj.weights @ traj.tau, 0.5)
    if make is hermite_simpson:
        assert np.isclose(traj.weights @ traj.tau**3, 0.25)


@pytest.mark.parametrize("mesh", MESHES)
def test_bspline_reproduces_cubic_and_its_derivatives(mesh):
    tau = np.linspace(0, 1, 41)
    B0, B1, B2 = basis_matrices(12, 4, tau, MESHES[mesh](9))
    assert np.allclose(B0.sum(axis=1), 1.0)   # partition of unity, including τ = 1
    target = 0.3 - 1.2 * tau + 2.0 * tau**2 - 0.7 * tau**3
    c, *_ = np.linalg.lstsq(B0, target, rcond=None)
    assert np.allclose(B0 @ c, target, atol=1e-12)
    assert np.allclose(B1 @ c, -1.2 + 4.0 * tau - 2.1 * tau**2, atol=1e-9)
    assert np.allclose(B2 @ c, 4.0 - 4.2 * tau, atol=1e-8)


def test_bspline_time_scaling():
    T = ca.MX.sym("T")
    traj = bspline(10, _bounds(1), T, 0.5, n_control=12, order=4)
    c = np.linspace(0.0, 1.1, 12) ** 2
    f = ca.Function("qva", [traj.w, T], [traj.q, traj.v, traj.a])
    q1, v1, a1 = (np.array(x).ravel() for x in f(c, 1.0))
    q2, v2, a2 = (np.array(x).ravel() for x in f(c, 2.0))
    assert np.allclose(q1, q2) and np.allclose(v1, 2 * v2) and np.allclose(a1, 4 * a2)
    assert np.isclose(q1[0], c[0]) and np.isclose(q1[-1], c[-1])   # clamped ends


def test_graded_mesh_nodes():
    nodes = mesh_nodes(50, 0.85, 4.0)
    steps = np.diff(nodes)
    assert len(nodes) == 51 and nodes[0] == 0.0 and nodes[-1] == 1.0 and np.all(steps > 0)
    assert np.isclose(nodes, 0.85).any()                         # the grading starts on a node
    coarse, fine = steps[nodes[:-1] < 0.85 - 1e-12], steps[nodes[:-1] >= 0.85 - 1e-12]
    assert np.allclose(coarse, coarse[0]) and np.allclose(fine, fine[0])
    assert 3.5 < coarse[0] / fine[0] < 4.5
    assert np.allclose(mesh_nodes(10), np.linspace(0, 1, 11))
