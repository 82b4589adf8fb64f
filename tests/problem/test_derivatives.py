"""The point-by-point (lifted) NLP derivatives equal CasADi's own automatic ones."""

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from iid_pin.problem.build import build_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT



@pytest.mark.slow
@pytest.mark.parametrize("problem", ["svj", "svja"])
@pytest.mark.parametrize("method", ["trapezoidal", "hermite_simpson", "bspline"])
def test_lifted_derivatives_match_casadi(problem, method):
    spec = load_problem(ROOT / "problems" / f"{problem}.toml", intervals=6, method=method)
    built = build_problem(spec)   # compiled point functions (native.py) when a C compiler is found
    # CasADi's own derivatives need the point function as SX (a compiled one has no second derivatives)
    reference = build_problem(dataclasses.replace(spec, solver=dataclasses.replace(spec.solver, compile=False)))
    auto = ca.nlpsol("auto", "ipopt", reference.nlp, {"print_time": False, "ipopt": {"print_level": 0}})
    rng = np.random.default_rng(1)
    x = built.x0 + 0.05 * rng.standard_normal(len(built.x0))
    lam = rng.standard_normal(len(built.lbg))
    ours = built.nlp_options
    pairs = {
        "hessian": (ca.triu(auto.get_function("nlp_hess_l")(x, [], 0.7, lam)),
                    ca.triu(ours["hess_lag"](x, [], 0.7, lam))),
        "jacobian": (auto.get_function("nlp_jac_g")(x, [])[1], ours["jac_g"](x, [])[1]),
        "gradient": (auto.get_function("nlp_grad_f")(x, [])[1], ours["grad_f"](x, [])[1]),
    }
    for name, (reference, lifted) in pairs.items():
        scale = max(float(ca.norm_inf(reference)), 1.0)
        assert float(ca.norm_inf(reference - lifted)) <= 1e-10 * scale, name


def test_without_a_compiler_the_virtual_machine_is_used(monkeypatch, tmp_path):
    from iid_pin.problem import native

    monkeypatch.setattr(native, "compiler", lambda: None)
    x = ca.SX.sym("x")
    assert native.compiled([ca.Function("f", [x], [x**2])], "f") is None
    built = build_problem(load_problem(ROOT / "problems" / "svj.toml", intervals=4, method="trapezoidal"))
    f, grad = built.nlp_options["grad_f"](built.x0, [])
    assert np.isfinite(float(f)) and np.all(np.isfinite(np.array(grad)))


def test_compiled_library_is_cached(monkeypatch, tmp_path):
    from iid_pin.problem import native

    if native.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("IID_PIN_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    fn = ca.Function("square_sum", [x], [ca.sumsqr(x)])
    first = native.compiled([fn], "tiny")
    assert first is not None and float(first[0]([1.0, 2.0])) == 5.0
    libraries = list(tmp_path.glob("tiny_*.so"))
    assert len(libraries) == 1
    stamp = libraries[0].stat().st_mtime_ns
    native.compiled([fn], "tiny")                    # same source: no rebuild
    assert libraries[0].stat().st_mtime_ns == stamp
    assert not list(tmp_path.glob("tmp*"))           # no half-built files left behind


def test_unloadable_library_falls_back(monkeypatch, tmp_path, capsys):
    from iid_pin.problem import native

    if native.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("IID_PIN_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    fn = ca.Function("cube", [x], [x**3])
    assert native.compiled([fn], "broken") is not None
    (library,) = tmp_path.glob("broken_*.so")
    library.write_bytes(b"not a shared library")
    assert native.compiled([fn], "broken") is None
    assert "virtual machine" in capsys.readouterr().err
