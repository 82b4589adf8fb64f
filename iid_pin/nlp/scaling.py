"""Variable scaling for IPOPT: the NLP is solved in x~ = x / d, with d from the variables' bounds.

Collocation variables span five orders of magnitude (joint accelerations bounded at 2000 rad/s², activations
in [0, 1]); IPOPT scales only the objective and the constraint rows, so the Newton steps of the unscaled
problem are dominated by the large variables. With d_i = max(1, max(|lb_i|, |ub_i|) / BOUND_FRACTION)
the large variables come within about ±20 in x~; variables already within [−20, 20] are left as they
are. The optimum is the same but IPOPT's path to it differs, shorter on some problems and longer on
others, so it is a problem-file choice (`[solver] scaling`); a fraction of 5 (every variable O(1)) led some
non-convex problems to other local optima (measurements: docs/problem_format.md, docs/formulation.md).
"""

import casadi as ca
import numpy as np

BOUND_FRACTION = 20.0


def variable_scale(lbx: np.ndarray, ubx: np.ndarray) -> np.ndarray:
    """The scale d of each variable from its bounds (1 for unbounded or small variables)."""
    lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
    magnitude = np.maximum(np.where(np.isfinite(lbx), np.abs(lbx), 0.0), np.where(np.isfinite(ubx), np.abs(ubx), 0.0))
    return np.maximum(1.0, magnitude / BOUND_FRACTION)


def scaled_nlp(nlp: dict, derivatives: dict, scale: np.ndarray) -> tuple[dict, dict]:
    """The NLP in x~ = x / scale, and its nlpsol derivative options (grad_f, jac_g, hess_lag) when the
    unscaled ones are given: grad~ = d ∘ grad, J~ = J D, H~ = D H D."""
    x = nlp["x"]
    xs = ca.MX.sym("x_scaled", x.numel())
    d = ca.DM(scale)
    unscaled = d * xs
    fg = ca.Function("nlp_fg", [x], [nlp["f"], nlp["g"]])
    f, g = fg(unscaled)
    scaled = {"x": xs, "f": f, "g": g}
    if not derivatives:
        return scaled, {}
    p = ca.MX.sym("p", 0, 1)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", nlp["g"].shape[0])
    D = ca.diag(d)
    f_x, grad = derivatives["grad_f"](unscaled, p)
    g_x, jac = derivatives["jac_g"](unscaled, p)
    hess = derivatives["hess_lag"](unscaled, p, lam_f, lam_g)
    return scaled, {
        "grad_f": ca.Function("nlp_grad_f", [xs, p], [f_x, d * grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [xs, p], [g_x, ca.mtimes(jac, D)], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [xs, p, lam_f, lam_g], [ca.triu(ca.mtimes([D, hess, D]))],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
