"""IPOPT through CasADi, with progress lines, Ctrl-C that stops cleanly, and the last iterate kept."""

import signal
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class SolveOutcome:
    """What IPOPT returned: the (last) iterate, its status and statistics."""

    x: np.ndarray
    objective: float
    g: np.ndarray
    status: str
    success: bool
    iterations: int
    wall_time: float
    interrupted: bool


class _Progress(ca.Callback):
    """Iteration callback: prints a line every ``every`` iterations, stops on request."""

    def __init__(self, nx: int, ng: int, lbg, ubg, every: int, out):
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg, self.ubg = lbg, ubg
        self.every = every
        self.out = out
        self.iteration = 0
        self.stop_requested = False
        self.started = time.perf_counter()
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.dense(1)
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, args):
        if self.out is not None and self.iteration % self.every == 0:
            g = np.array(args[2]).ravel()
            viol = max_violation(g, self.lbg, self.ubg)
            elapsed = time.perf_counter() - self.started
            print(f"  iter {self.iteration:5d}  objective {float(args[1]):+.6e}  "
                  f"max violation {viol:.2e}  {elapsed:6.1f} s", file=self.out, flush=True)
        self.iteration += 1
        return [1 if self.stop_requested else 0]


def max_violation(g, lbg, ubg) -> float:
    """Largest amount by which g leaves [lbg, ubg] (0 if inside)."""
    if len(g) == 0:
        return 0.0
    return float(np.max(np.maximum(np.maximum(lbg - g, g - ubg), 0.0)))


WARM_START = {"mu_init": 1e-4, "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
              "warm_start_mult_bound_push": 1e-6}


def solve_nlp(nlp: dict, x0, lbx, ubx, lbg, ubg, options: dict, progress_every: int = 10,
              out=None, warm: bool = False, derivatives: dict | None = None) -> SolveOutcome:
    """Solve with IPOPT; Ctrl-C stops at the next iteration and still returns the last iterate.

    ``warm``: x0 is close to the solution (a coarse-mesh optimum), so start with a small barrier
    parameter instead of IPOPT's 0.1, which would first push the iterate away from active bounds."""
    nx, ng = nlp["x"].shape[0], nlp["g"].shape[0]
    progress = _Progress(nx, ng, lbg, ubg, progress_every, out)
    ipopt_options = {
        "print_level": 0, "sb": "yes", "max_iter": options.get("max_iter", 3000),
        "tol": options.get("tol", 1e-8), "linear_solver": options.get("linear_solver", "mumps"),
        "mu_strategy": "adaptive", "constr_viol_tol": options.get("tol", 1e-8),
        **(WARM_START if warm else {}),
    }
    solver = ca.nlpsol("iid_pin_nlp", "ipopt", nlp, {
        "ipopt": ipopt_options, "print_time": False, "iteration_callback": progress,
        "iteration_callback_step": 1, "error_on_fail": False, **(derivatives or {}),
    })

    def request_stop(signum, frame):
        progress.stop_requested = True

    previous = signal.signal(signal.SIGINT, request_stop)
    started = time.perf_counter()
    try:
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        x = np.array(sol["x"]).ravel()
        f = float(sol["f"])
        g = np.array(sol["g"]).ravel()
    finally:
        signal.signal(signal.SIGINT, previous)
    wall = time.perf_counter() - started
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    interrupted = progress.stop_requested
    if interrupted:
        status = "Interrupted_By_User"
    return SolveOutcome(x=x, objective=f, g=g, status=status,
                        success=bool(stats.get("success", False)) and not interrupted,
                        iterations=int(stats.get("iter_count", progress.iteration)), wall_time=wall,
                        interrupted=interrupted)
