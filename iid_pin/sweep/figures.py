"""The sweep's comparison figures from its case files: each task draws those of the converged cases whose
results carry its report (``registry().sweep_hooks``), e.g. pedaling's per-condition panels and crank
rotation's start points side by side."""

from pathlib import Path

from iid_pin.registry import registry


def write_figures(cases: list, rows: list, out_dir: Path, load, references: dict | None = None) -> list:
    """PNGs in ``out_dir/figures`` of the converged results (``load``: path -> Result); ``references``:
    condition -> measured file (``--reference-dir``), for the tasks that draw them."""
    converged = {r.case: r.file for r in rows if r.converged and r.file}
    results = {name: load(path) for name, path in converged.items()}
    folder = Path(out_dir) / "figures"
    written = []
    for report, hooks in registry().sweep_hooks.items():
        if hooks.figures is not None:
            mine = {n: r for n, r in results.items() if report in r.provenance.reports}
            written += hooks.figures(cases, mine, folder, references or {})
    return written

