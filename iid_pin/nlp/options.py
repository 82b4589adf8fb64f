"""The options of the problem file's ``[solver]`` table, typed and read strictly."""

from dataclasses import dataclass

from iid_pin.base.toml_reader import Table

LINEAR_SOLVERS = ("mumps", "spral", "ma27", "ma57")
SCALINGS = ("bounds", "none")


@dataclass(frozen=True)
class SolverOptions:
    """How the NLP is built and solved; change one with ``dataclasses.replace``."""

    max_iter: int = 3000
    tol: float = 1e-8            # IPOPT's tol and constr_viol_tol
    print_every: int = 10        # iterations between progress lines
    linear_solver: str = "mumps"
    compile: bool = True         # the per-point functions compiled to C (cached; iid_pin/problem/native.py)
    scaling: str = "none"        # "bounds": solve in variables scaled by their bounds (iid_pin/nlp/scaling.py)


def read_solver_options(table: Table) -> SolverOptions:
    """The solver options of ``[solver]``; the caller finishes the table (it also holds ``[solver.outer]``)."""
    return SolverOptions(
        max_iter=table.number("max_iter", 3000, low=1, integer=True),
        tol=table.number("tol", 1e-8, low=1e-14, high=1.0),
        print_every=table.number("print_every", 10, low=1, integer=True),
        linear_solver=table.string("linear_solver", "mumps", choices=LINEAR_SOLVERS),
        compile=table.boolean("compile", True),
        scaling=table.string("scaling", "none", choices=SCALINGS),
    )
