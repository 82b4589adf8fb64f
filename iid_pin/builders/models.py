"""Every bundled built model at once: urdf/svj.urdf, svja.urdf, cyclist.urdf and arm_crank.urdf from the
OpenSim models in urdf/sources/ (the logic of scripts/build_models.py)."""

from __future__ import annotations

from pathlib import Path

from iid_pin.base.atomic import write_text_atomic
from iid_pin.builders.arm_crank import build_arm_crank_urdf
from iid_pin.builders.cyclist import RIDER_HEIGHT, RIDER_MASS, BikeFit, build_cyclist_urdf
from iid_pin.builders.jumper import build_urdf


def build_models(sources: Path, out_dir: Path, height: float | None = None, mass: float | None = None,
                 fit: BikeFit | None = None, rider_height: float = RIDER_HEIGHT,
                 rider_mass: float = RIDER_MASS, toes: bool = False) -> list[Path]:
    """Write the jumpers (scaled to ``height`` m, ``mass`` kg; None: the OpenSim model's size), the cyclist
    (``rider_height``, ``rider_mass`` on the bike ``fit``) and the arm on the crank into ``out_dir``, from
    2D_gait.osim and arm26.osim in ``sources``; the paths written, in that order. ``toes``: the jumpers with a
    toe segment on an MTP joint (iid_pin.builders.jumper.build_spec)."""
    sources, out_dir = Path(sources), Path(out_dir)
    gait, arm = sources / "2D_gait.osim", sources / "arm26.osim"
    out_dir.mkdir(parents=True, exist_ok=True)
    texts = {name: build_urdf(gait, arm, with_arms=with_arms, height=height, mass=mass, urdf_dir=out_dir, toes=toes)
             for name, with_arms in (("svj", False), ("svja", True))}
    texts["cyclist"] = build_cyclist_urdf(gait, fit or BikeFit(), rider_height, rider_mass)
    texts["arm_crank"] = build_arm_crank_urdf(arm)
    return [write_text_atomic(out_dir / f"{name}.urdf", text) for name, text in texts.items()]
