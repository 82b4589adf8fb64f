"""Where the tests find the repository's files: one definition, whatever subfolder a test file sits in.

A module rather than only conftest fixtures because parametrize lists and module-level constants need the
paths at import time; conftest.py offers the same paths as the ``root`` and ``shared_data`` fixtures.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the shared data folder next to the repo root (../shared/data); absent in some checkouts, its tests skip
SHARED_DATA = ROOT.parent / "shared" / "data"
