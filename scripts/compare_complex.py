#!/usr/bin/env python3
"""The seed's pedaling optimization both ways, condition LP: `python scripts/compare_complex.py [--budget 300]
[-N 10] [--set KEY=VALUE]` runs Box's Complex method around the muscle sharing (problems/pedaling_complex*.toml)
and the single IPOPT NLP with the design free, for p = q = 2 and max-max, and prints the table
(docs/formulation.md, "The seed's pedaling optimization both ways"). `--max-max-study` runs the max-max
Complex instead under other settings, restarts from the best vertex, another seed, more vertices
(MAX_MAX_STUDY), against the NLP, and the NLP from 20 random designs (its local optima); `--rf-study` the
remedies for the Complex's stall on the kinks instead (RF_STUDY: Complex-RF, restarts around the best vertex).
`--basin-study`: where the max-max Complex ends (BASIN_STUDY: Box from seeds 0, 3, 4, 5, multi-start, and
Complexes started halfway and 0.9 of the way from the file's start to the NLP's optimum), the NLP's local
optimum next to seed 0's end,
and line scans of the outer criterion from each Complex's design to both optima (one basin or two), and
along each design parameter through both optima. `--global-study`: a global stage from the file's own start,
without the NLP's answer (GLOBAL_STUDY: the fraction of random designs that solve, starting vertices drawn
until feasible, multi-start over them, and the p = q = 2 Complex continued into max-max).
`--jump [--jump-budget 5000] [--time-limit 1800]`: the seed's jump optimization both ways instead
(problems/svj_complex.toml against svj.toml, bspline, 12 control points)."""

import argparse
import sys

from iid_pin.base.errors import script_exit_code
from iid_pin.studies.complex_studies import run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problems", nargs="*")
    parser.add_argument("-N", "--intervals", type=int, default=None)
    parser.add_argument("--budget", type=int, default=None, help="the Complex method's evaluations (files: 300)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    parser.add_argument("--max-max-study", action="store_true", help="the max-max settings of MAX_MAX_STUDY")
    parser.add_argument("--rf-study", action="store_true", help="the max-max settings of RF_STUDY")
    parser.add_argument("--basin-study", action="store_true", help="BASIN_STUDY and the line scans")
    parser.add_argument("--global-study", action="store_true", help="the feasible fraction, GLOBAL_STUDY, continuation")
    parser.add_argument("--jump", action="store_true", help="the jump both ways (svj_complex.toml, svj.toml)")
    parser.add_argument("--jump-budget", type=int, default=None, help="the jump Complex's evaluations (file: 5000)")
    parser.add_argument("--time-limit", type=float, default=None, help="the jump Complex's wall time, s (file: 1800)")
    args = parser.parse_args(argv)
    flags = {"max-max": args.max_max_study, "rf": args.rf_study, "basin": args.basin_study,
             "global": args.global_study, "jump": args.jump}
    study = next((name for name in ("jump", "basin", "global", "max-max", "rf") if flags[name]), None)
    return script_exit_code("compare_complex",
                            lambda: run(args.problems, args.intervals, args.budget, args.set, study, args.jump_budget, args.time_limit))


if __name__ == "__main__":
    sys.exit(main())
