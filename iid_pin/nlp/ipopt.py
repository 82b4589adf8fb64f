"""IPOPT through CasADi, with progress lines, a stop request that ends a run cleanly, and the last iterate kept."""

import os
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from iid_pin.nlp.options import SolverOptions
from iid_pin.nlp.scaling import scaled_nlp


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
        self.stop = None                 # a threading.Event set by whoever handles Ctrl-C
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
        if self.stop is not None and self.stop.is_set():
            self.stop_requested = True
        return [1 if self.stop_requested else 0]


def max_violation(g, lbg, ubg) -> float:
    """Largest amount by which g leaves [lbg, ubg] (0 if inside)."""
    if len(g) == 0:
        return 0.0
    return float(np.max(np.maximum(np.maximum(lbg - g, g - ubg), 0.0)))


# IPOPT asks MUMPS for 10x its workspace estimate by default (mumps_mem_percent 1000), allocated at every
# factorization; 50 % saves 10-20 % of each one with the same iterates. When the estimate is short, IPOPT
# doubles it and factorizes again. Ordering: MUMPS picks AMF below ~10k rows and METIS above, and on collocation
# KKT matrices METIS's factor is the larger one (1.1-1.6x) and grows faster than the mesh, so large systems use
# QAMD (6) and small ones keep MUMPS's AMF and their iterates. Measurements: docs/formulation.md, Solver.
MUMPS = {"mumps_mem_percent": 50}
QAMD_FROM_ROWS = 10_000
WARM_START = {"mu_init": 1e-4, "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
              "warm_start_mult_bound_push": 1e-6}


class IpoptSolver:
    """One IPOPT instance per NLP (and one more for warm starts), created once and run many times with
    new bounds (parameter values) and starting points. ``stop`` (a threading.Event) ends a run at the next
    iteration and still returns its last iterate; signal handling belongs to the caller (the CLI), so a
    solver can run off the main thread."""

    def __init__(self, nlp: dict, lbg, ubg, options: SolverOptions, derivatives: dict | None = None, stop=None,
                 scale: np.ndarray | None = None):
        self.scale = np.ones(nlp["x"].numel()) if scale is None else np.asarray(scale, float)
        if scale is not None:
            nlp, derivatives = scaled_nlp(nlp, derivatives or {}, self.scale)
        self.nlp, self.options, self.derivatives = nlp, options, derivatives or {}
        self.lbg, self.ubg = lbg, ubg
        self.stop = stop
        self._instances = {}

    @staticmethod
    def _mumps_options(kkt_rows: int) -> dict:
        return {**MUMPS, **({"mumps_pivot_order": 6} if kkt_rows >= QAMD_FROM_ROWS else {})}

    def _instance(self, warm: bool, progress_every: int, out):
        if warm not in self._instances:
            # MUMPS calls CasADi's OpenBLAS, which reads this when IPOPT's plugin first loads: its extra threads
            # only spin (system time close to the solve's wall time; twice the CPU under load, as in a parallel
            # sweep; docs/formulation.md, Solver). An explicit setting is kept.
            os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
            nx, ng = self.nlp["x"].shape[0], self.nlp["g"].shape[0]
            progress = _Progress(nx, ng, self.lbg, self.ubg, progress_every, out)
            ipopt_options = {
                "print_level": 0, "sb": "yes", "max_iter": self.options.max_iter,
                "tol": self.options.tol, "linear_solver": self.options.linear_solver,
                "mu_strategy": "adaptive", "constr_viol_tol": self.options.tol,
                **(self._mumps_options(nx + ng) if self.options.linear_solver == "mumps" else {}),
                **(WARM_START if warm else {}),
            }
            solver = ca.nlpsol("iid_pin_nlp", "ipopt", self.nlp, {
                "ipopt": ipopt_options, "print_time": False, "iteration_callback": progress,
                "iteration_callback_step": 1, "error_on_fail": False, **self.derivatives,
            })
            self._instances[warm] = (solver, progress)
        solver, progress = self._instances[warm]
        progress.every, progress.out = progress_every, out
        progress.iteration, progress.started, progress.stop_requested = 0, time.perf_counter(), False
        progress.stop = self.stop
        return solver, progress

    def run(self, x0, lbx, ubx, progress_every: int = 10, out=None, warm: bool = False) -> SolveOutcome:
        """Solve from ``x0`` within [lbx, ubx]. ``warm``: x0 is close to the solution (a coarse-mesh or
        previous optimum), so start with a small barrier parameter instead of IPOPT's 0.1, which would
        first push the iterate away from active bounds."""
        solver, progress = self._instance(warm, progress_every, out)
        started = time.perf_counter()
        d = self.scale
        sol = solver(x0=np.asarray(x0, float) / d, lbx=np.asarray(lbx, float) / d, ubx=np.asarray(ubx, float) / d,
                     lbg=self.lbg, ubg=self.ubg)
        wall = time.perf_counter() - started
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        interrupted = progress.stop_requested
        if interrupted:
            status = "Interrupted_By_User"
        return SolveOutcome(x=np.array(sol["x"]).ravel() * d, objective=float(sol["f"]), g=np.array(sol["g"]).ravel(),
                            status=status, success=bool(stats.get("success", False)) and not interrupted,
                            iterations=int(stats.get("iter_count", progress.iteration)), wall_time=wall,
                            interrupted=interrupted)
