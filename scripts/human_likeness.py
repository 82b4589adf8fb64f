#!/usr/bin/env python3
"""The human-likeness targets of issue 23 on the three studies, per variant (baseline, passive joint moments,
passive fibre force, both): `python scripts/human_likeness.py [--case svj pedaling crank] [--variant baseline
both] [--intervals N] [--json FILE]` (iid_pin/studies/human_likeness.py; each solve takes minutes)."""

import argparse
import json

from iid_pin.studies.human_likeness import CASES, VARIANTS, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", nargs="*", help=f"case names or studies: {', '.join(c.name for c in CASES)}; "
                                                  "jump, pedaling, crank (default: all)")
    parser.add_argument("--variant", nargs="*", choices=list(VARIANTS), help="default: all")
    parser.add_argument("--intervals", type=int, help="override every problem's mesh (default: the file's)")
    parser.add_argument("--json", help="also write the table as JSON")
    args = parser.parse_args()
    table = run(args.case, args.variant, args.intervals)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=1)


if __name__ == "__main__":
    main()
