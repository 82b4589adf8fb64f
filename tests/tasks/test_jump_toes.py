"""The squat jump on the jumper with a toe segment (scripts/build_models.py --toes): a coarse solve starts
flat-footed, rises onto the forefoot about the MTP and takes off, and the MTP spring is the published one."""

import math

import numpy as np
import pytest

from iid_pin.builders.jumper import build_urdf
from iid_pin.problem.spec import load_problem
from iid_pin.solve.driver import solve_problem

from tests.paths import ROOT

SOURCES = ROOT / "urdf" / "sources"


def toes_problem(tmp_path, with_arms: bool = False) -> str:
    """svj.toml (svja.toml) on the toe-segment model: the floor wrench on the toe segment at the toe tip (COP
    between the ball and the tip), the heel force on the foot until the MTP turns, the MTP spring."""
    name = "svja" if with_arms else "svj"
    (tmp_path / f"{name}_toes.urdf").write_text(
        build_urdf(SOURCES / "2D_gait.osim", SOURCES / "arm26.osim", with_arms=with_arms, urdf_dir=tmp_path, toes=True))
    text = (ROOT / "problems" / f"{name}.toml").read_text()
    replacements = {
        f'urdf = "../urdf/{name}.urdf"': f'urdf = "{name}_toes.urdf"',
        'heel = "heel"\ntoe = "toe"': 'heel = "ball"\ntoe = "toe"\nrear = "heel"\nrear_lift_joint = "mtp_angle"',
        "\n[forces.foot]\n": '\n[forces.mtp]\nelement = "passive_joint"\njoints = { mtp_angle = { scale = 2.0 } }\n\n[forces.foot]\n',
        "posture_deg = { root_pitch = 0.0,": "posture_deg = { root_pitch = 0.0, mtp_angle = 0.0,",
    }
    for old, new in replacements.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}_toes.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_coarse_toe_jump_rolls_onto_the_forefoot_and_takes_off(tmp_path):
    spec = load_problem(toes_problem(tmp_path), intervals=10)
    result, prepared = solve_problem(spec, out=None)
    assert result.converged
    mtp = result.motion.joint("mtp_angle")
    bw = result.summary.values["body_weight"]
    # held flat-footed at the start, the heel up about the MTP (toes flat) at take-off, then off the floor
    assert result.motion.q[0, mtp] == pytest.approx(0.0, abs=1e-6)
    assert math.degrees(result.motion.q[-1, mtp]) > 10.0
    assert result.forces.contacts.force[0, 0, 2] == pytest.approx(bw, rel=1e-5)
    assert result.forces.contacts.force[-1, 0, 2] == pytest.approx(0.0, abs=1e-5 * bw)
    assert result.summary.values["jump_height"] > 0.15
    # the MTP moment is the lumped linear spring: -2 (25 q + 2 q')
    element = next(e for e in prepared.built.elements if e.name == "mtp")
    law = element.laws[0]
    assert (law.stiffness, law.damping, law.scale) == (25.0, 2.0, 2.0)
    assert np.all(result.motion.q[:, mtp] >= -1e-8)
