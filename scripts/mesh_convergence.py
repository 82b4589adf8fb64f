#!/usr/bin/env python3
"""Mesh dependence of the jump predictions: `python scripts/mesh_convergence.py [-N 50] [--set KEY=VALUE]`
solves each problem × transcription at N, 2N, 4N intervals and prints a Markdown table (docs/mesh_convergence.md)."""

import argparse
import sys

from iid_pin.studies.bench import mesh_convergence
from iid_pin.base.errors import script_exit_code


def main(argv=None) -> int:
    """Run the mesh study; a user error (problem file, override, mesh size) prints one message, exit code 2."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problems", nargs="*")
    parser.add_argument("-N", "--intervals", type=int, default=50)
    parser.add_argument("--transcriptions", nargs="*", default=["trapezoidal", "hermite_simpson", "bspline"])
    parser.add_argument("--factors", nargs="*", type=int, default=[1, 2, 4])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    args = parser.parse_args(argv)
    return script_exit_code("mesh_convergence",
                            lambda: mesh_convergence(args.problems or None, args.intervals, args.transcriptions, tuple(args.factors), args.set))


if __name__ == "__main__":
    sys.exit(main())
