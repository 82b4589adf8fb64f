#!/usr/bin/env python3
"""IPOPT against fatrop (the stage-wise interior-point solver in CasADi's wheel) on one NLP in stage form:
`python scripts/stagewise_proxy.py [-N 50 100] [--solvers ipopt fatrop] [--separated]`.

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

import argparse
import sys
from functools import partial

from iid_pin.base.errors import UserError
from iid_pin.studies.stagewise_proxy import proxy_table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-N", "--intervals", type=int, nargs="+", default=[50])
    parser.add_argument("--solvers", nargs="+", default=["ipopt", "fatrop"])
    parser.add_argument("--separated", action="store_true")
    args = parser.parse_args(argv)
    try:
        proxy_table(args.intervals, args.solvers, args.separated, out=partial(print, flush=True))
    except UserError as exc:
        print(f"stagewise_proxy: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
