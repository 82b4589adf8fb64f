"""Polynomial coordinates (Bernstein basis in normalized time): the basis, its exact derivatives, a rest-to-rest
motion whose optimum is known in closed form, and bad input."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from iid_pin.base.errors import UserError
from iid_pin.problem.spec import load_problem
from iid_pin.solve.driver import solve_problem
from iid_pin.transcription.polynomial import bernstein_basis, fit_polynomial, polynomial_rows

I_AXIS = 0.05      # kg m², about a vertical axis: gravity does no work
URDF = f"""<?xml version="1.0"?>
<robot name="turntable">
  <link name="base"/>
  <link name="disc">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" iyy="0.01" izz="{I_AXIS}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="100"/></joint>
</robot>
"""


def _rows(*rows):
    return [np.asarray(ca.DM(r)).ravel() for r in rows]


def test_basis_is_a_partition_of_unity_with_bezier_end_values():
    tau = np.linspace(0, 1, 11)
    B0, B1, _ = bernstein_basis(5, tau)
    np.testing.assert_allclose(B0.sum(axis=1), 1.0, atol=1e-14)
    assert (B0 >= 0).all()
    b = np.array([0.2, 0.5, -0.1, 0.3, 0.9, 1.1])
    q, v, _ = _rows(*polynomial_rows(tau, 2.0, b))
    assert q[0] == pytest.approx(b[0]) and q[-1] == pytest.approx(b[-1])
    assert v[0] == pytest.approx(5 * (b[1] - b[0]) / 2.0) and v[-1] == pytest.approx(5 * (b[5] - b[4]) / 2.0)


def test_derivatives_are_exact():
    b = np.array([0.2, -0.4, 0.7, 0.1, 0.0])
    h, T0 = 1e-5, 1.7
    taus = np.array([0.3 - h, 0.3, 0.3 + h])
    qq, vv, aa = _rows(*polynomial_rows(taus, T0, b))
    assert vv[1] == pytest.approx((qq[2] - qq[0]) / (2 * h * T0), rel=1e-7)
    assert aa[1] == pytest.approx((qq[2] - 2 * qq[1] + qq[0]) / (h * T0) ** 2, rel=1e-4)
    assert aa[1] == pytest.approx((vv[2] - vv[0]) / (2 * h * T0), rel=1e-7)


def test_fit_recovers_a_polynomial_exactly():
    tau = np.linspace(0, 1, 20)
    exact = 1.0 - 2.0 * tau + 3.0 * tau**4
    b = fit_polynomial(tau, exact, 4)
    np.testing.assert_allclose(_rows(*polynomial_rows(tau, 1.0, b))[0], exact, atol=1e-12)


def _problem(tmp_path, coordinate: str) -> Path:
    (tmp_path / "turntable.urdf").write_text(URDF)
    path = tmp_path / "turntable.toml"
    path.write_text(f"""
[model]
urdf = "turntable.urdf"
[transcription]
method = "hermite_simpson"
intervals = 20
[duration]
guess = 0.8
min = 0.8
max = 0.8
[initial]
posture_deg = {{ turn = 0.0 }}
[forces.drive]
element = "reserve"
joints = ["turn"]
max = 10.0
[coordinates.turn]
parameterization = "polynomial"
{coordinate}
[solver]
print_every = 1000
""")
    return path


def test_rest_to_rest_minimum_acceleration_is_the_cubic(tmp_path):
    """From rest at 0 to rest at D in T, min ∫ q̈² dt is q = D (3τ² − 2τ³) (Euler–Lagrange: q'''' = 0). With
    degree 5, b0 = b1 = 0 and b4 = b5 = D held, the free b2, b3 must be the cubic's degree-5 Bernstein
    coefficients 0.3 D and 0.7 D; the reserve's cost mean (I q̈ / max)² is then 12 D² I² / (T⁴ max²). (Within
    ~1e-5: the cost is Simpson's rule on the mesh, exact up to degree 3, not on the degree-6 integrand.)"""
    D = 1.2
    path = _problem(tmp_path, f"degree = 5\ncoefficients = [0, 0, 0.1, 0.2, {D}, {D}]\nfixed = [0, 1, 4, 5]\n"
                              "bounds = [-3, 3]\n")
    result, _ = solve_problem(load_problem(path))
    assert result.converged, result.status
    p = result.parameters.values
    assert p["turn_b2"] == pytest.approx(0.3 * D, abs=2e-5) and p["turn_b3"] == pytest.approx(0.7 * D, abs=2e-5)
    tau = result.motion.time / 0.8
    np.testing.assert_allclose(result.motion.q[:, 0], D * (3 * tau**2 - 2 * tau**3), atol=2e-5)
    np.testing.assert_allclose(result.motion.a[:, 0], D * (6 - 12 * tau) / 0.8**2, atol=1e-3)
    assert result.solve.objective == pytest.approx(12 * D**2 * I_AXIS**2 / (0.8**4 * 10.0**2), rel=1e-3)


@pytest.mark.parametrize("coordinate, key", [
    ("degree = -1", "degree"),
    ("degree = 2.5", "degree"),
    ("degree = 3\ncoefficients = [0, 1]", "coefficients"),
    ("degree = 2\nfixed = [3]\ncoefficients = [0, 1, 2]", "fixed"),
    ("degree = 2\nfixed = [0]", "fixed"),
    ("degree = 2\ncoefficients = [0, 1, nan]", "coefficients"),
    ("degree = 2\ncoefficients = [0, 1, 5]\nbounds = [-3, 3]", "coefficients"),
])
def test_bad_polynomial_input_names_the_key(tmp_path, coordinate, key):
    path = _problem(tmp_path, coordinate)
    with pytest.raises(UserError) as info:
        load_problem(path)
    assert info.value.key == f"coordinates.turn.{key}" and info.value.file == str(path)


def test_polynomial_keys_on_another_parameterization(tmp_path):
    path = _problem(tmp_path, "degree = 3")
    path.write_text(path.read_text().replace('parameterization = "polynomial"', 'parameterization = "fourier"'))
    with pytest.raises(UserError) as info:
        load_problem(path)
    assert info.value.key == "coordinates.turn.degree"


def test_bad_input_exits_2(tmp_path, capsys):
    from iid_pin.cli import main
    path = _problem(tmp_path, "degree = -2")
    assert main(["solve", str(path), "-o", str(tmp_path / "out.h5")]) == 2
    assert "degree" in capsys.readouterr().err
    assert not (tmp_path / "out.h5").exists()
