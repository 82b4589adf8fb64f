#!/usr/bin/env python3
"""Benchmark the squat-jump problems (SVJ, SVJA) under every transcription: `python scripts/bench.py [-N 50 100 200] [--set KEY=VALUE]`."""

import argparse
import sys

from iid_pin.studies.bench import run_benchmark
from iid_pin.base.errors import script_exit_code


def main(argv=None) -> int:
    """Run the benchmark; a user error (problem file, override, mesh size) prints one message, exit code 2."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("problems", nargs="*")
    parser.add_argument("-N", "--intervals", type=int, nargs="+", default=[50])
    parser.add_argument("--transcriptions", nargs="*", default=["trapezoidal", "hermite_simpson", "bspline"])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    args = parser.parse_args(argv)
    return script_exit_code("bench",
                            lambda: run_benchmark(args.problems or None, args.intervals, args.transcriptions, overrides=args.set))


if __name__ == "__main__":
    sys.exit(main())
