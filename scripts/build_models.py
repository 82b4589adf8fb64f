#!/usr/bin/env python
"""Regenerate urdf/svj.urdf, urdf/svja.urdf, urdf/cyclist.urdf and urdf/arm_crank.urdf from the OpenSim models in
urdf/sources/.

    python scripts/build_models.py                       # jumpers at the OpenSim model's size, the seed's rider
    python scripts/build_models.py --height 1.80 --mass 75 --out-dir /tmp/subject
    python scripts/build_models.py --out-dir /tmp/fit --knee-flexion-bdc 25 --seat-tube-angle 74

The logic lives in iid_pin.builders (models.build_models; jumper, cyclist, arm_crank); this is only the command line. The
jumpers can be scaled at load time; the cyclist is built at its rider's size (the bike must not scale with him),
the arm on the crank at arm26's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from iid_pin.base.errors import UserError
from iid_pin.builders.cyclist import RIDER_HEIGHT, RIDER_MASS, BikeFit
from iid_pin.builders.models import build_models

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sources", type=Path, default=ROOT / "urdf" / "sources", help="folder with 2D_gait.osim and arm26.osim")
    ap.add_argument("--out-dir", type=Path, default=ROOT / "urdf", help="where svj.urdf and svja.urdf are written")
    ap.add_argument("--height", type=float, default=None, help="subject height in m (default: the model's)")
    ap.add_argument("--mass", type=float, default=None, help="subject mass in kg (default: the model's)")
    ap.add_argument("--toes", action="store_true",
                    help="jumpers with a toe segment on an MTP joint (the toe tip on the floor; docs/models.md)")
    fit = BikeFit()
    ap.add_argument("--rider-height", type=float, default=RIDER_HEIGHT, help="cyclist height in m (the seed's)")
    ap.add_argument("--rider-mass", type=float, default=RIDER_MASS, help="cyclist mass in kg (the seed's)")
    ap.add_argument("--crank-length", type=float, default=fit.crank_length, help="m")
    ap.add_argument("--seat-tube-angle", type=float, default=fit.seat_tube_angle_deg, help="deg from the horizontal")
    ap.add_argument("--knee-flexion-bdc", type=float, default=fit.knee_flexion_bdc_deg,
                    help="deg: sets the saddle height (knee flexion with the crank at bottom dead centre)")
    ap.add_argument("--pedal-angle-bdc", type=float, default=fit.pedal_angle_bdc_deg,
                    help="deg toe down: the foot angle at bottom dead centre assumed for --knee-flexion-bdc")
    ap.add_argument("--pelvis-tilt", type=float, default=fit.pelvis_tilt_deg, help="deg forward of upright")
    ap.add_argument("--hip-distance", type=float, default=None,
                    help="m from the bottom bracket to the hip along the seat tube (instead of --knee-flexion-bdc)")
    ap.add_argument("--sole-thickness", type=float, default=fit.sole_thickness, help="m, shoe sole under the foot")
    ap.add_argument("--cleat-stack", type=float, default=fit.cleat_stack,
                    help="m, from the shoe sole's underside to the pedal spindle axis")
    ap.add_argument("--cleat-setback", type=float, default=fit.cleat_setback,
                    help="m, spindle behind the ball of the foot (metatarsal heads)")
    ap.add_argument("--pedal-mass", type=float, default=fit.pedal_mass, help="kg per pedal")
    ap.add_argument("--pedal-inertia", type=float, nargs=3, default=fit.pedal_inertia,
                    help="kg m^2 per pedal about its centre of mass (x, y = spindle, z)")
    args = ap.parse_args(argv)
    fit = BikeFit(args.crank_length, args.seat_tube_angle, args.knee_flexion_bdc, args.pedal_angle_bdc,
                  args.pelvis_tilt, args.hip_distance, args.sole_thickness, args.cleat_stack, args.cleat_setback,
                  args.pedal_mass, tuple(args.pedal_inertia))
    try:
        for path in build_models(args.sources, args.out_dir, args.height, args.mass, fit, args.rider_height,
                                 args.rider_mass, toes=args.toes):
            print(f"wrote {path}")
    except UserError as exc:
        print(f"build_models: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
