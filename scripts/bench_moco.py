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
import os
import sys
from pathlib import Path

from iid_pin.studies.bench_moco import run_variant, table
from iid_pin.base.errors import UserError

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mesh", type=int, nargs="+", default=[50], help="mesh intervals (default 50)")
    parser.add_argument("--variant", choices=["dynamics", "activations", "knee", "patella"], nargs="+", default=["dynamics", "activations"])
    parser.add_argument("-o", "--out", default="results/bench_moco", help="folder for results and logs")
    parser.add_argument("--threads", type=int, default=2, help="Moco's threads (default 2)")
    parser.add_argument("--on-our-model", action="store_true",
                        help="also solve Moco on an .osim made like our model (our muscle paths and knee)")
    parser.add_argument("--moco", choices=["solve", "reuse", "skip"], default="solve",
                        help="solve Moco's problems (default), reuse the solves found in the folder, or skip them")
    args = parser.parse_args()
    try:
        import importlib.util
        if importlib.util.find_spec("opensim") is None:
            raise UserError("needs opensim (pip install opensim)")
        if any(n < 2 for n in args.mesh):
            raise UserError("must be >= 2", key="--mesh")
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        names = {"dynamics": "activation dynamics", "activations": "activations as controls",
                 "knee": "activation dynamics, moving knee", "patella": "activation dynamics, moving knee and patella"}
        rows = []
        for variant in args.variant:
            for mesh in args.mesh:
                rows += run_variant(names[variant], mesh, out.resolve(), args.threads, args.moco,
                                     on_our_model=args.on_our_model)
    except UserError as exc:
        print(f"bench_moco: error: {exc}", file=sys.stderr)
        sys.exit(2)
    print()
    print(table(rows))
    print(f"\nload: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} (1, 5, 15 min), "
          f"{os.cpu_count()} cores")
