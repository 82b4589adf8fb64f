"""IPOPT against fatrop (the stage-wise interior-point solver in CasADi's wheel) on one NLP in stage form
(scripts/stagewise_proxy.py).

The NLP is a bound-form squat jump written by hand in fatrop's form x_{k+1} = F(x_k, u_k): svj.urdf's
dynamics (symbolic RNEA) and its 12 muscles (path lengths, rigid-tendon strength, 0 <= f <= N(q, v)),
the foot flat (root joints held at 0: the floor reaction is RNEA's root rows, F_z >= 0 and friction 0.8),
Hermite–Simpson written explicitly with linear midpoint accelerations (state x_k = q, v, a, T; control
u_k = the next node's a and the muscle forces at the node and the midpoint), free push-off time T, a
static squat at t = 0, take-off (F_z(T) = 0), objective −(COM height + v_z²/2g) at T + 1e-3 effort +
0.05 T. It is a proxy of `problems/svj.toml` with `activation = "bound"` (that problem's KKT system has
the same size and IPOPT the same cost per iteration outside the functions, ≈ 10 ms at N = 50), not the
problem itself: it measures what a stage-wise solver would buy (docs/formulation.md, Solver).
``--separated`` writes the midpoint states as variables with implicit defects (IPOPT only).
"""

from __future__ import annotations

import time
from pathlib import Path

import casadi as ca
import numpy as np

from iid_pin.base.errors import UserError
from iid_pin.model.loading import load_human
from iid_pin.model.muscles import path_length, strength
from iid_pin.model.symbolic import SymbolicDynamics

JOINTS = ["ankle_angle", "knee_angle", "hip_flexion", "lumbar_extension"]
START_DEG = [25.0, -90.0, 80.0, -10.0]      # problems/svj.toml's squat
FINAL_DEG = [0.0, -5.0, 5.0, 0.0]           # its final guess
V_MAX, A_MAX, G = 30.0, 2000.0, 9.81
SVJ_URDF = str(Path(__file__).resolve().parents[2] / "urdf" / "svj.urdf")


def point_function(urdf: str):
    """(P, COM, F_max, limits): P(q, v, a, f) -> (rows, F_z / body weight) at one point; rows: joint torque
    residuals (= 0), F_z and the friction cone (>= 0), f − N(q, v) in kN (<= 0)."""
    human = load_human(urdf)
    model = human.pin_model
    sym = SymbolicDynamics(model)
    index = [model.idx_vs[model.getJointId(j)] for j in JOINTS]
    n, m = len(JOINTS), len(human.muscles)
    q, v, a, f = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n), ca.SX.sym("f", m)

    def full(x):
        out = ca.SX.zeros(model.nv)
        for i, k in enumerate(index):
            out[k] = x[i]
        return out

    Q, V, A = full(q), full(v), full(a)
    tau = sym.rnea(Q, V, A)
    lengths = ca.vertcat(*[path_length(mu, lambda link: sym.frame_pose(Q, link)) for mu in human.muscles])
    arms = ca.jacobian(lengths, q)
    speeds = ca.mtimes(arms, v)
    strengths = ca.vertcat(*[strength(mu, lengths[i], speeds[i]) for i, mu in enumerate(human.muscles)])
    weight = sym.total_mass * G
    fx, fz = tau[0], tau[1]
    rows = ca.vertcat((tau[index] + ca.mtimes(arms.T, f)) / weight, fz / weight,
                      (0.8 * fz - fx) / weight, (0.8 * fz + fx) / weight, (f - strengths) / 1000.0)
    com = sym.com(Q)
    P = ca.Function("point", [q, v, a, f], [rows, fz / weight])
    COM = ca.Function("com", [q, v], [com[2], ca.mtimes(ca.jacobian(com, q), v)[2]])
    f_max = np.array([mu.max_isometric_force for mu in human.muscles])
    lower = np.array([model.lowerPositionLimit[model.idx_qs[model.getJointId(j)]] for j in JOINTS])
    upper = np.array([model.upperPositionLimit[model.idx_qs[model.getJointId(j)]] for j in JOINTS])
    return P, COM, f_max, (lower, upper)


class StageNLP:
    """Variables, bounds and constraints appended stage by stage in fatrop's order (x_k, u_k, ...; the gap
    x_{k+1} − F(x_k, u_k) first, then stage k's path rows), with the equality flag of every row."""

    def __init__(self):
        self.w, self.lbw, self.ubw, self.w0 = [], [], [], []
        self.g, self.lbg, self.ubg, self.gap = [], [], [], []

    def variable(self, name, size, lower, upper, guess):
        x = ca.MX.sym(name, size)
        self.w.append(x)
        self.lbw += list(lower)
        self.ubw += list(upper)
        self.w0 += list(guess)
        return x

    def rows(self, expr, lower, upper, gap=False):
        self.g.append(expr)
        self.lbg += list(lower)
        self.ubg += list(upper)
        self.gap += [gap] * expr.shape[0]

    def equality(self):
        return [gap or lo == hi for gap, lo, hi in zip(self.gap, self.lbg, self.ubg)]


def build(N: int, separated: bool, urdf: str = SVJ_URDF):
    """The proxy NLP at N intervals: (nlp dict, NLP arrays)."""
    P, COM, f_max, (q_lo, q_hi) = point_function(urdf)
    n, m = len(JOINTS), len(f_max)
    q0, qT = np.radians(START_DEG), np.radians(FINAL_DEG)
    q_lo, q_hi = np.minimum(q_lo, q0), np.maximum(q_hi, q0)
    row_lo = [0.0] * n + [0.0] * 3 + [-np.inf] * m
    row_hi = [0.0] * n + [np.inf] * 3 + [0.0] * m
    nlp = StageNLP()

    def state(k, free=True):
        s = k / N
        lo = list(q_lo) + [-V_MAX] * n + [-A_MAX] * n + [0.15] if free else list(q0) + [0.0] * (2 * n) + [0.15]
        hi = list(q_hi) + [V_MAX] * n + [A_MAX] * n + [1.5] if free else list(q0) + [0.0] * (2 * n) + [1.5]
        x = nlp.variable(f"x{k}", 3 * n + 1, lo, hi, list(q0 + min(s, 1.0) * (qT - q0)) + [0.0] * (2 * n) + [0.5])
        return x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n]

    q, v, a, T = state(0, free=False)
    duration, effort = T, 0
    for k in range(N):
        u = nlp.variable(f"u{k}", n + 2 * m, [-A_MAX] * n + [0.0] * (2 * m), [A_MAX] * n + list(f_max) * 2,
                         [0.0] * n + list(0.3 * f_max) * 2)
        a_next, f_node, f_mid = u[:n], u[n:n + m], u[n + m:]
        h = T / N
        a_mid = (a + a_next) / 2
        q1, v1, a1, T1 = state(k + 1)
        if separated:
            mid = nlp.variable(f"m{k}", 2 * n, list(q_lo) + [-V_MAX] * n, list(q_hi) + [V_MAX] * n,
                               list(q0 + (k + 0.5) / N * (qT - q0)) + [0.0] * n)
            q_mid, v_mid = mid[:n], mid[n:]
            defects = ca.vertcat(q1 - q - h / 6 * (v + 4 * v_mid + v1), v1 - v - h / 6 * (a + 4 * a_mid + a1),
                                 q_mid - (q + q1) / 2 - h / 8 * (v - v1), v_mid - (v + v1) / 2 - h / 8 * (a - a1),
                                 a1 - a_next, T1 - T)
            nlp.rows(defects, [0.0] * defects.shape[0], [0.0] * defects.shape[0], gap=True)
        else:
            v_next = v + h / 6 * (a + 4 * a_mid + a_next)
            v_mid = (v + v_next) / 2 + h / 8 * (a - a_next)
            q_next = q + h / 6 * (v + 4 * v_mid + v_next)
            q_mid = (q + q_next) / 2 + h / 8 * (v - v_next)
            gap = ca.vertcat(q1, v1, a1, T1) - ca.vertcat(q_next, v_next, a_next, T)
            nlp.rows(gap, [0.0] * (3 * n + 1), [0.0] * (3 * n + 1), gap=True)
        nlp.rows(P(q, v, a, f_node)[0], row_lo, row_hi)
        nlp.rows(P(q_mid, v_mid, a_mid, f_mid)[0], row_lo, row_hi)
        # Simpson's weights per point: h/6 at the ends, 2h/6 at inner nodes (shared), 4h/6 at midpoints
        effort += h * ((1 if k == 0 else 2) / 6 * ca.sumsqr(f_node / f_max) + 4 / 6 * ca.sumsqr(f_mid / f_max))
        q, v, a, T = q1, v1, a1, T1
    f_last = nlp.variable("u_last", m, [0.0] * m, f_max, 0.3 * f_max)
    effort += T / N / 6 * ca.sumsqr(f_last / f_max)
    end = ca.vertcat(q, v, a, T)
    # a last stage without controls holds the objective (fatrop's interface wants one)
    x_end = nlp.variable("x_end", 3 * n + 1, [-np.inf] * (3 * n + 1), [np.inf] * (3 * n + 1),
                         nlp.w0[-(3 * n + 1) - m:-m])
    nlp.rows(x_end - end, [0.0] * (3 * n + 1), [0.0] * (3 * n + 1), gap=True)
    rows, fz = P(q, v, a, f_last)
    nlp.rows(ca.vertcat(rows, fz), row_lo + [0.0], row_hi + [0.0])
    height, speed = COM(x_end[:n], x_end[n:2 * n])
    objective = -(height + speed ** 2 / (2 * G)) + 1e-3 * effort + 0.05 * duration
    return {"x": ca.vertcat(*nlp.w), "f": objective, "g": ca.vertcat(*nlp.g)}, nlp


def solve(nlp: dict, arrays: StageNLP, solver: str) -> dict:
    """One solve; its status, iterations, objective, T, wall time and time outside the function calls."""
    if solver == "ipopt":
        options = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-8, "ipopt.mu_strategy": "adaptive",
                   "ipopt.max_iter": 3000}
    else:
        options = {"structure_detection": "auto", "equality": arrays.equality(), "print_time": False,
                   "fatrop.print_level": 0, "fatrop.tol": 1e-8, "fatrop.max_iter": 3000}
    S = ca.nlpsol("proxy", solver, nlp, options)
    started = time.perf_counter()
    sol = S(x0=arrays.w0, lbx=arrays.lbw, ubx=arrays.ubw, lbg=arrays.lbg, ubg=arrays.ubg)
    wall = time.perf_counter() - started
    stats = S.stats()
    functions = sum(t for name, t in stats.items() if name.startswith("t_wall_nlp"))
    iterations = int(stats.get("iter_count", 0))
    return {"solver": solver, "status": str(stats.get("return_status", "?")), "success": bool(stats.get("success")),
            "iterations": iterations, "objective": float(sol["f"]),
            "T": float(np.array(sol["x"]).ravel()[3 * len(JOINTS)]), "wall": wall, "functions": functions,
            "outside_ms": 1e3 * (wall - functions) / max(iterations, 1)}


def proxy_table(intervals=(50,), solvers=("ipopt", "fatrop"), separated: bool = False, out=print) -> list[dict]:
    """Build the proxy at each mesh and solve it with each solver: a Markdown table through ``out``, the rows.
    UserError before any solve for an unknown solver, fatrop with ``separated``, or a mesh below 2."""
    unknown = [s for s in solvers if s not in ("ipopt", "fatrop")]
    if unknown or min(intervals) < 2 or (separated and "fatrop" in solvers):
        raise UserError("--solvers takes ipopt and fatrop (--separated: ipopt only), -N >= 2")
    out("| N | form | variables | constraints | solver | status | iterations | objective | T s | wall s | "
        "functions s | ms/iteration outside the functions |\n|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for N in intervals:
        nlp, arrays = build(N, separated)
        for solver in solvers:
            r = solve(nlp, arrays, solver)
            rows.append({"N": N, **r})
            out(f"| {N} | {'separated' if separated else 'explicit'} | {nlp['x'].shape[0]} | "
                f"{nlp['g'].shape[0]} | {solver} | {r['status']} | {r['iterations']} | {r['objective']:.6f} | "
                f"{r['T']:.4f} | {r['wall']:.2f} | {r['functions']:.2f} | {r['outside_ms']:.2f} |")
    return rows
