"""Exact NLP derivatives assembled point by point.

The physics at every constraint point is one SX Function y = P(z). Left to itself, CasADi differentiates
the NLP through ``P.map`` with one forward-over-reverse sweep per Hessian colour (~30 sweeps over all
points). Here the point Jacobian and the point Hessian of μᵀP(z) are built once symbolically, mapped over
the points, and combined with the (cheap) derivatives of everything else by the chain rule:

    L(x) = Φ(x, Y(x)),  Y_k = P(z_k(x))
    ∇²L = Φ_xx + Φ_xY J + Jᵀ Φ_Yx + Jᵀ Φ_YY J + Z_xᵀ blockdiag(∇²_z(μ_kᵀ P)) Z_x + ∇²_x(wᵀ z(x)),
    J = blockdiag(P_z) Z_x,  μ = Φ_Y,  w = blockdiag(P_z)ᵀ μ

(the last term is zero unless z depends nonlinearly on x, as with B-splines through 1/T).
"""

import casadi as ca

from iid_pin.problem.native import compiled


def _blockdiag(stacked: ca.MX, width: int) -> ca.MX:
    """(rows, width·K) side-by-side blocks -> block-diagonal (rows·K, width·K)."""
    return ca.diagcat(*ca.horzsplit(stacked, width))


def lifted_derivatives(x: ca.MX, f: ca.MX, g: ca.MX, y_sym: ca.MX, z: ca.MX, point: ca.Function,
                       compile_label: str | None = None) -> tuple:
    """Substituted (f, g) in x alone, and nlpsol options {'grad_f', 'jac_g', 'hess_lag'}.

    ``f`` and ``g`` are written in x and the symbols ``y_sym`` (ny, K) standing for ``point`` (z -> y)
    evaluated at the columns of ``z`` (nz, K), an expression of x. With ``compile_label`` the point
    function, its Jacobian and Hessian run as compiled C (native.py) when a compiler is available.
    """
    nz, K = z.shape
    ny = y_sym.shape[0]
    zs = ca.SX.sym("z", nz)
    ys = point(zs)
    mus = ca.SX.sym("mu", ny)
    point_jac = ca.Function("point_jacobian", [zs], [ca.jacobian(ys, zs)], ["z"], ["jac"])
    point_hess = ca.Function("point_hessian", [zs, mus], [ca.hessian(ca.dot(mus, ys), zs)[0]],
                             ["z", "mu"], ["hess"])
    if compile_label:
        point, point_jac, point_hess = compiled([point, point_jac, point_hess], compile_label) or (
            point, point_jac, point_hess)

    y = point.map(K, "thread", 2)(z)
    yv = ca.vec(y_sym)
    p = ca.MX.sym("p", 0, 1)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.shape[0])

    z_x = ca.jacobian(ca.vec(z), x)
    jac_blocks = _blockdiag(point_jac.map(K, "thread", 2)(z), nz)
    j_y = ca.mtimes(jac_blocks, z_x)

    def at_solution(expr):
        return ca.substitute([expr], [y_sym], [y])[0]

    grad_f = ca.gradient(f, x) + ca.mtimes(j_y.T, ca.gradient(f, yv))
    jac_g = ca.jacobian(g, x) + ca.mtimes(ca.jacobian(g, yv), j_y)

    phi = lam_f * f + ca.dot(lam_g, g)
    hess, grad = ca.hessian(phi, ca.vertcat(x, yv))
    nx = x.shape[0]
    h_xx, h_xy, h_yy = hess[:nx, :nx], hess[:nx, nx:], hess[nx:, nx:]
    mu = grad[nx:]
    h_z = _blockdiag(point_hess.map(K, "thread", 2)(z, ca.reshape(mu, ny, K)), nz)
    cross = ca.mtimes(h_xy, j_y)
    total = h_xx + cross + cross.T + ca.mtimes([j_y.T, h_yy, j_y]) + ca.mtimes([z_x.T, h_z, z_x])
    w = ca.MX.sym("w", nz * K)
    curvature = ca.hessian(ca.dot(w, ca.vec(z)), x)[0]
    if curvature.nnz():
        total += ca.substitute([curvature], [w], [ca.mtimes(jac_blocks.T, mu)])[0]

    f_x, g_x = at_solution(f), at_solution(g)
    options = {
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f_x, at_solution(grad_f)], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g_x, at_solution(jac_g)], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(at_solution(total))],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
    return f_x, g_x, y, options
