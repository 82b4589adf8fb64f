#!/usr/bin/env python3
"""Fuzz the bundled problem and study files: `python scripts/fuzz.py [--per-file 200] [--seed 0] [--files NAME ...]
[--mode load|build|solve] [--jobs 2]` (iid_pin/studies/fuzz.py)."""

import sys

from iid_pin.studies.fuzz import main

if __name__ == "__main__":
    sys.exit(main())
