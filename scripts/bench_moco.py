#!/usr/bin/env python3
"""iid_pin against OpenSim Moco on Moco's predictive squat-to-stand, both variants, one after the other:
`python scripts/bench_moco.py [--mesh 50 100] [--variant dynamics|activations|knee|patella] [-o DIR] [--moco solve|reuse|skip]`
(knee: ours on urdf/squat_to_stand_knee.urdf, the knee translating as OpenSim's; patella: on
urdf/squat_to_stand_knee_patella.urdf, the patella on its own joints too; both against Moco's activation-dynamics
solve).

Prints a Markdown table (wall time, iterations, each tool's objective, iid_pin's solution by Moco's goal) and
the machine's load. Needs `opensim` (pip install opensim). Moco's activation-dynamics solve at N = 50 takes
about half an hour on 2 cores; --moco reuse takes Moco's solves already in DIR (and leaves out the rows of
those it does not find there), --moco skip solves ours only (still evaluated by Moco's goal). --on-our-model
adds Moco on the .osim made like our model, with iid_pin's gap and speed-up against that optimum.
"""

import argparse
import sys

from iid_pin.base.errors import UserError
from iid_pin.studies.bench_moco import SHORT_NAMES, machine_load, run_bench, table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mesh", type=int, nargs="+", default=[50], help="mesh intervals (default 50)")
    parser.add_argument("--variant", choices=list(SHORT_NAMES), nargs="+", default=["dynamics", "activations"])
    parser.add_argument("-o", "--out", default="results/bench_moco", help="folder for results and logs")
    parser.add_argument("--threads", type=int, default=2, help="Moco's threads (default 2)")
    parser.add_argument("--on-our-model", action="store_true",
                        help="also solve Moco on an .osim made like our model (our muscle paths and knee)")
    parser.add_argument("--moco", choices=["solve", "reuse", "skip"], default="solve",
                        help="solve Moco's problems (default), reuse the solves found in the folder, or skip them")
    args = parser.parse_args(argv)
    try:
        rows = run_bench(args.variant, args.mesh, args.out, args.threads, args.moco, args.on_our_model)
    except UserError as exc:
        print(f"bench_moco: error: {exc}", file=sys.stderr)
        return 2
    print()
    print(table(rows))
    print(f"\n{machine_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
