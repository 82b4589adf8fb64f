"""``iid-pin sweep --reference-dir DIR``: measured files, one per condition named after it
(``<condition>.csv|.txt|.mot|.sto``), and each task's validation table of its cases against them
(``registry().sweep_hooks``, e.g. the crank-rotation study's per start point)."""

from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.registry import registry

REFERENCE_SUFFIXES = (".csv", ".txt", ".mot", ".sto")


def find_references(directory, conditions: list) -> dict:
    """condition name -> its measured file in ``directory``; a folder without any is an error."""
    directory = Path(directory)
    if not directory.is_dir():
        raise UserError("no such folder", file=str(directory), key="--reference-dir")
    found = {}
    for condition in conditions:
        path = next((directory / f"{condition}{s}" for s in REFERENCE_SUFFIXES
                     if (directory / f"{condition}{s}").is_file()), None)
        if path is not None:
            found[condition] = path
    if not found:
        raise UserError(f"no reference file for any condition ({', '.join(conditions)}; "
                        f"{'|'.join(REFERENCE_SUFFIXES)})", file=str(directory), key="--reference-dir")
    return found


def write_validation(cases: list, rows: list, out_dir: Path, load, references: dict) -> tuple[list, list]:
    """Each task's validation table of its converged cases against the measured files (condition -> path):
    (written paths, the tables' text). ``load``: path -> Result."""
    results = {r.case: load(r.file) for r in rows if r.converged and r.file}
    written, tables = [], []
    for report, hooks in registry().sweep_hooks.items():
        mine = {n: r for n, r in results.items() if report in r.provenance.reports}
        if hooks.validate is not None and mine:
            paths, text = hooks.validate(cases, mine, references, out_dir)
            written += paths
            tables.append(text)
    return written, tables
