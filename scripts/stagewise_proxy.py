#!/usr/bin/env python3
"""IPOPT against fatrop (the stage-wise interior-point solver in CasADi's wheel) on one NLP in stage form:
`python scripts/stagewise_proxy.py [-N 50 100] [--solvers ipopt fatrop] [--separated]`.

The NLP, a hand-written bound-form proxy of problems/svj.toml, and what it measures: iid_pin/studies/stagewise_proxy.py
(docs/formulation.md, Solver). ``--separated`` writes the midpoint states as variables with implicit defects
(IPOPT only).
"""

import argparse
import sys
from functools import partial

from iid_pin.base.errors import script_exit_code
from iid_pin.studies.stagewise_proxy import proxy_table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-N", "--intervals", type=int, nargs="+", default=[50])
    parser.add_argument("--solvers", nargs="+", default=["ipopt", "fatrop"])
    parser.add_argument("--separated", action="store_true")
    args = parser.parse_args(argv)
    return script_exit_code("stagewise_proxy",
                            lambda: proxy_table(args.intervals, args.solvers, args.separated, out=partial(print, flush=True)))


if __name__ == "__main__":
    sys.exit(main())
