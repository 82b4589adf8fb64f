"""`iid-pin import-osim MODEL.osim -o urdf/NAME.urdf`: an OpenSim model as our URDF with its muscles.

Prints what was read and written, every approximation, what was left out and, where ``opensim`` is
installed, each muscle's length and moment-arm errors against OpenSim over its coordinates' ranges.
Wire into the CLI with ``add_arguments(subparser)`` and ``run(args) -> exit code`` (0 ok, 2 bad input).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.base.atomic import atomic_path


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the import-osim options to a (sub)parser."""
    parser.add_argument("model", help="OpenSim model file (.osim, OpenSim 4 XML)")
    parser.add_argument("-o", "--output", metavar="URDF", help="URDF to write (default urdf/<model>.urdf)")
    parser.add_argument("--skip-unknown", action="store_true",
                        help="import the model without its muscles of unsupported classes (listed)")
    parser.add_argument("--fit-wraps", action="store_true",
                        help="replace each wrap object by a via point fitted to OpenSim's own lengths and moment arms "
                             "(needs opensim); without it wrap objects are ignored (straight segments)")
    parser.add_argument("--coupled-translations", choices=("pin", "joints"), default="pin",
                        help="a CustomJoint's translations that are functions of its rotation (the knee's splines): "
                             "pin (default) replaces them by the best-fit fixed centre; joints keeps them as prismatic "
                             "joints tied to the rotation's coordinate by polynomial couplers (<couplers>, held in a "
                             "problem by the coordinate_coupler element)")
    parser.add_argument("--coupled-bodies", choices=("fixed", "joints"), default="fixed",
                        help="a body moved only by dependent coordinates of a CoordinateCouplerConstraint (the patella): "
                             "fixed (default) on the body it moves least against; joints keeps it on its own joints, each "
                             "tied to the independent coordinate by a polynomial coupler")
    parser.add_argument("--no-check", action="store_true",
                        help="do not compare lengths and moment arms with OpenSim (even where it is installed)")
    return parser


def run(args, out=None) -> int:
    """Import, write the URDF atomically, print the report; 0, or 2 through UserError for bad input."""
    from iid_pin.opensim.check import compare_with_opensim, error_lines, opensim_available
    from iid_pin.opensim.importer import import_osim, urdf_text

    out = out or sys.stdout
    source = Path(args.model)
    if not source.is_file():
        raise UserError("OpenSim model file not found", file=str(source))
    imported = import_osim(source, skip_unknown=args.skip_unknown, fit_wraps=args.fit_wraps,
                           coupled_translations=getattr(args, "coupled_translations", "pin"),
                           coupled_bodies=getattr(args, "coupled_bodies", "fixed"))
    target = Path(args.output) if args.output else Path("urdf") / f"{source.stem}.urdf"
    if target.parent and not target.parent.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
    text = urdf_text(imported, target)
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    mass = sum(link.mass for link in imported.links)
    print(f"read      {source}: OpenSim model {imported.name}", file=out)
    print(f"wrote     {target}: {len(imported.dofs)} degrees of freedom ({', '.join(imported.dofs)}), "
          f"{len(imported.muscles)} muscles, {len(imported.contacts)} contact spheres, {mass:.4f} kg", file=out)
    print(f"approximated ({len(imported.approximations)}):", file=out)
    for subject, text_ in imported.approximations:
        print(f"  {subject}: {text_}", file=out)
    if imported.left_out:
        print(f"left out ({len(imported.left_out)}):", file=out)
        for text_ in imported.left_out:
            print(f"  {text_}", file=out)
    wrapped = [m.name for m in imported.muscles if "wrap object" in m.path_note and "ignored" in m.path_note]
    if wrapped and opensim_available():
        print(f"hint: {len(wrapped)} muscles have wrap objects ignored; --fit-wraps replaces each by a via point fitted "
              "to OpenSim's lengths and moment arms", file=out)
    if args.no_check:
        return 0
    if not opensim_available():
        print("no comparison with OpenSim: the opensim package is not installed (pip install opensim)", file=out)
        return 0
    errors, version = compare_with_opensim(source, target)
    print(f"against OpenSim {version} (each muscle over the grid of the coordinates it crosses, the others at "
          f"their default; {os.path.basename(str(target))} as written):", file=out)
    for line in error_lines(errors):
        print(f"  {line}", file=out)
    return 0
