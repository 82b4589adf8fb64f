"""The jumpers' optional toe segment (iid_pin.builders.jumper, toes=True): where the MTP joint, the toe tip and
the ball sit, the mass split, and that the bundled (rigid-foot) models are what the builder writes without it."""

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.builders.jumper import LITERATURE, MTP_RANGE, build_urdf
from iid_pin.model.loading import load_human
from iid_pin.opensim.reader import parse_osim

from tests.paths import ROOT

SOURCES = ROOT / "urdf" / "sources"
GAIT, ARM = SOURCES / "2D_gait.osim", SOURCES / "arm26.osim"


@pytest.fixture(scope="module", params=[False, True], ids=["svj", "svja"])
def models(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("toes")
    paths = {}
    for toes in (False, True):
        text = build_urdf(GAIT, ARM, with_arms=request.param, urdf_dir=out, toes=toes)
        paths[toes] = out / f"{'toes' if toes else 'rigid'}.urdf"
        paths[toes].write_text(text)
    return {toes: load_human(p) for toes, p in paths.items()} | {("text", toes): p.read_text() for toes, p in paths.items()}


def _link_masses(text: str) -> dict:
    root = ET.fromstring(text)
    return {link.get("name"): float(link.find("inertial/mass").get("value"))
            for link in root.iter("link") if link.find("inertial") is not None}


def _frames(model, q=None):
    data = model.createData()
    q = pin.neutral(model) if q is None else q
    pin.framesForwardKinematics(model, data, q)
    return {f.name: data.oMf[model.getFrameId(f.name)].translation.copy() for f in model.frames}, data


def _q(model, **values):
    q = pin.neutral(model)
    for name, value in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def test_without_toes_the_bundled_models_are_written():
    for with_arms, name in ((False, "svj"), (True, "svja")):
        assert build_urdf(GAIT, ARM, with_arms=with_arms, urdf_dir=ROOT / "urdf") == (ROOT / "urdf" / f"{name}.urdf").read_text()


def test_toe_geometry(models):
    rigid, toes = models[False].pin_model, models[True].pin_model
    f_rigid, _ = _frames(rigid)
    f_toes, _ = _frames(toes)
    # heel, ankle and every segment above the foot where they were: only the foot's structure changed
    for frame in ("heel", "sole", "shank", "thigh", "pelvis", "torso"):
        np.testing.assert_allclose(f_toes[frame] - f_toes["heel"], f_rigid[frame] - f_rigid["heel"], atol=1e-12)
    # the toe tip and the ball on the floor; the tip one foot length (Winter ratio of the reference height)
    # in front of the back of the heel, the ball below the 2D_gait mtp centre, 2.9 cm below it
    height = float(re.search(r'iid_reference height="([0-9.]+)"', (ROOT / "urdf" / "svj.urdf").read_text())[1])
    for frame in ("toe", "ball", "heel"):
        assert abs(f_toes[frame][2]) < 1e-12 and abs(f_rigid.get(frame, f_rigid["toe"])[2]) < 1e-12   # floor z = 0
    assert f_toes["toe"][0] - f_toes["heel"][0] == pytest.approx(LITERATURE["winter_foot_length_ratio"][0] * height, abs=1e-9)
    mtp = f_toes["mtp_link"]
    assert mtp[0] == pytest.approx(f_toes["ball"][0], abs=1e-12)
    assert mtp[2] - f_toes["ball"][2] == pytest.approx(0.0288, abs=5e-4)
    # the ball lies behind the rigid foot's pivot (front of 2D_gait's forefoot sphere), the tip well in front
    heel_t, heel_r = f_toes["heel"][0], f_rigid["heel"][0]
    assert f_toes["ball"][0] - heel_t < f_rigid["toe"][0] - heel_r < f_toes["toe"][0] - heel_t
    j = toes.joints[toes.getJointId("mtp_angle")]
    assert (toes.lowerPositionLimit[j.idx_q], toes.upperPositionLimit[j.idx_q]) == pytest.approx(MTP_RANGE)


def test_mass_split_between_foot_and_toes(models):
    rigid, toes = _link_masses(models[("text", False)]), _link_masses(models[("text", True)])
    assert sum(toes.values()) == pytest.approx(sum(rigid.values()), rel=1e-9)
    gait = parse_osim(GAIT)
    mass = {b: gait.bodies[b].mass for b in ("talus_r", "calcn_r", "toes_r")}
    assert toes["toes"] == pytest.approx(2 * mass["toes_r"], rel=1e-9)
    assert toes["foot"] == pytest.approx(2 * (mass["talus_r"] + mass["calcn_r"]), rel=1e-9)
    assert rigid["foot"] == pytest.approx(toes["foot"] + toes["toes"], rel=1e-9)


def test_mtp_dorsiflexion_lifts_the_heel_with_the_toes_flat(models):
    toes = models[True].pin_model
    flat, _ = _frames(toes)
    up, _ = _frames(toes, _q(toes, mtp_angle=math.radians(30)))
    for frame in ("toe", "ball"):
        np.testing.assert_allclose(up[frame], flat[frame], atol=1e-12)
    assert up["heel"][2] > flat["heel"][2] + 0.05
    rolled, _ = _frames(toes, _q(toes, root_pitch=math.radians(10)))
    np.testing.assert_allclose(rolled["toe"], flat["toe"], atol=1e-12)   # root_pitch turns about the toe tip
    assert rolled["ball"][2] > flat["ball"][2]
