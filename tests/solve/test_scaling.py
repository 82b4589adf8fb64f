"""Variable scaling: the scaled NLP's derivatives are the chain rule of the unscaled ones, and a scaled
solve reaches the unscaled optimum."""

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from iid_pin.problem.build import build_problem
from iid_pin.solve.driver import PreparedProblem
from iid_pin.problem.spec import load_problem
from iid_pin.nlp.scaling import scaled_nlp, variable_scale

from tests.paths import ROOT



def test_scale_follows_the_larger_bound_and_leaves_small_variables_alone():
    lb = np.array([-2000.0, -50.0, 0.0, -np.inf, 0.15, -3.0])
    ub = np.array([2000.0, 50.0, 1.0, np.inf, 1.5, 40.0])
    assert np.allclose(variable_scale(lb, ub), [100.0, 2.5, 1.0, 1.0, 1.0, 2.0])


@pytest.mark.slow
def test_scaled_derivatives_equal_casadi_on_the_scaled_problem():
    spec = load_problem(ROOT / "problems" / "svj.toml", intervals=6)
    built = build_problem(spec)
    d = variable_scale(built.lbx, built.ubx)
    assert d.max() >= 100.0                     # accelerations: the scaling does something here
    nlp, ours = scaled_nlp(built.nlp, built.nlp_options, d)
    reference = build_problem(dataclasses.replace(spec, solver=dataclasses.replace(spec.solver, compile=False)))
    auto_nlp, _ = scaled_nlp(reference.nlp, {}, d)
    auto = ca.nlpsol("auto", "ipopt", auto_nlp, {"print_time": False, "ipopt": {"print_level": 0}})
    rng = np.random.default_rng(3)
    x = (built.x0 + 0.05 * rng.standard_normal(len(built.x0))) / d
    lam = rng.standard_normal(len(built.lbg))
    pairs = {
        "hessian": (ca.triu(auto.get_function("nlp_hess_l")(x, [], 0.7, lam)), ours["hess_lag"](x, [], 0.7, lam)),
        "jacobian": (auto.get_function("nlp_jac_g")(x, [])[1], ours["jac_g"](x, [])[1]),
        "gradient": (auto.get_function("nlp_grad_f")(x, [])[1], ours["grad_f"](x, [])[1]),
    }
    for name, (expected, got) in pairs.items():
        size = max(float(ca.norm_inf(expected)), 1.0)
        assert float(ca.norm_inf(expected - got)) <= 1e-10 * size, name


@pytest.mark.slow
def test_scaled_and_unscaled_solves_reach_the_same_optimum():
    spec = load_problem(ROOT / "problems" / "svj.toml", intervals=10,
                        overrides=["forces.muscles.activation=bound"])
    prepared = {scaling: PreparedProblem(build_problem(dataclasses.replace(
        spec, solver=dataclasses.replace(spec.solver, scaling=scaling)))) for scaling in ("bounds", "none")}
    scaled = prepared["bounds"].solve()
    assert prepared["none"].solve().converged and scaled.converged
    # the non-convex jump has several local optima, and which one a cold solve finds moves with the last digits
    # of the model; the same optimum means: the plain NLP started at the scaled one's solution stays there
    plain = prepared["none"].solve(warm_start=prepared["bounds"].last_x)
    assert plain.converged
    # each converged to IPOPT's tolerance in its own scaling: 2.2e-6 relative measured
    assert abs(scaled.solve.objective - plain.solve.objective) <= 1e-5 * abs(plain.solve.objective)
    assert np.allclose(scaled.motion.q, plain.motion.q, atol=1e-4)
