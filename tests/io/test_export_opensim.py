"""``iid-pin export RESULT.h5 --opensim DIR``: the files' format and values without OpenSim, and OpenSim
itself reading them back (in a subprocess: its bundled CasADi clashes with ours in one process).

With OpenSim (2D_gait.osim, gravity set to ours): every file is a TimeSeriesTable, the states file a
MocoTrajectory and a complete StatesTrajectory of the model (all of its states, nothing else); setting
the model's state from each row puts every mapped body (position and orientation), the joint centres and
the centre of mass where our Pinocchio model has them, with our COM velocity; the ExternalForces give the
.mot values; the controls insert into the MocoTrajectory; and OpenSim's inverse dynamics with our accelerations and the external loads needs no pelvis
residual and gives our joint torques (the two legs' sum for a lumped joint).
"""

import dataclasses
import importlib.util
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from iid_pin.cli import main
from iid_pin.export.command import export_opensim
from iid_pin.io.hdf5 import read_result, write_result
from iid_pin.io.sto import read_sto
from iid_pin.model.loading import load_human
from iid_pin.opensim.mapping import read_opensim_map
from iid_pin.solve.driver import solve_problem
from iid_pin.problem.spec import load_problem

from tests.paths import ROOT

OSIM = ROOT / "urdf" / "sources" / "2D_gait.osim"
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])   # p_ours = C p_osim
HAS_OPENSIM = importlib.util.find_spec("opensim") is not None
JOINT_CENTRES = {"ankle_angle": "ankle_r", "knee_angle": "knee_r", "hip_flexion": "hip_r", "lumbar_extension": "lumbar"}
DYNAMICS = ['forces.muscles.activation="dynamics"', 'forces.muscles.compliant_tendon=["soleus", "vasti"]']
BOUND = ['forces.muscles.activation="bound"']      # the bundled jumps have activation dynamics


def _solved(tmp_path_factory, name, method="hermite_simpson", overrides=(), intervals=10):
    spec = load_problem(ROOT / "problems" / f"{name}.toml", intervals=intervals, method=method,
                        overrides=list(overrides))
    result, _ = solve_problem(spec, out=None)
    assert result.converged, result.status
    folder = tmp_path_factory.mktemp(name)
    write_result(folder / f"{name}.h5", result)
    done = export_opensim(folder / f"{name}.h5", folder / "opensim")
    files = {p.name.split("_", 1)[1].split(".")[0]: p for p in done.files}
    return result, files, done


@pytest.fixture(scope="module")
def svj(tmp_path_factory):
    return _solved(tmp_path_factory, "svj", overrides=BOUND)


@pytest.fixture(scope="module")
def svj_dynamics(tmp_path_factory):
    # 12 intervals: at 10 this solve fails in step computation with one of the two thread counts (rounding)
    return _solved(tmp_path_factory, "svj", "trapezoidal", DYNAMICS, intervals=12)


@pytest.fixture(scope="module")
def svja(tmp_path_factory):
    return _solved(tmp_path_factory, "svja")


# ------------------------------------------------------------------ our side: FK in OpenSim's ground axes
def _ours(result):
    """Per node: mapped body poses, joint centres, COM, and the coordinate accelerations OpenSim needs."""
    human = load_human(result.provenance.model_path)
    osim = read_opensim_map(result.provenance.model_path)
    model, data = human.pin_model, human.pin_model.createData()
    cols = [result.motion.joint(model.names[j]) for j in range(1, model.njoints)]
    root = osim.body(osim.root.body)
    nodes = []
    for q, v, a in zip(result.motion.q[:, cols], result.motion.v[:, cols], result.motion.a[:, cols]):
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        bodies = {}
        for b in osim.bodies:
            m = data.oMf[model.getFrameId(b.link, pin.FrameType.BODY)]
            bodies[b.path] = (C.T @ (m.translation + m.rotation @ b.xyz), C.T @ m.rotation @ C)
        joints = {osim_name: C.T @ data.oMi[model.getJointId(ours)].translation
                  for ours, osim_name in JOINT_CENTRES.items() if model.existJointName(ours)}
        fid = model.getFrameId(root.link, pin.FrameType.BODY)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        vel = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        arm = data.oMf[fid].rotation @ root.xyz
        a_point = acc.linear + np.cross(acc.angular, arm) + np.cross(vel.angular, np.cross(vel.angular, arm))
        udot = {c.path: c.scale * a[model.getJointId(c.joint) - 1] for c in osim.coordinates}
        tilt, tx, ty = osim.root.coordinates
        udot.update({tilt: (C.T @ acc.angular)[2], tx: (C.T @ a_point)[0], ty: (C.T @ a_point)[1]})
        nodes.append({"bodies": bodies, "joints": joints, "udot": udot})
    return nodes, osim


# ------------------------------------------------------------------ without OpenSim
@pytest.mark.slow
def test_states_file_holds_our_coordinates_in_radians_and_activations(svj):
    result, files, done = svj
    table = read_sto(files["states"])
    osim = read_opensim_map(ROOT / "urdf" / "svj.urdf")
    assert table.metadata["inDegrees"] == "no" and table.metadata["version"] == "1"
    assert int(table.metadata["nRows"]) == result.n_nodes and int(table.metadata["nColumns"]) == len(table.labels) + 1
    assert int(table.metadata["num_states"]) == len(table.labels) and table.metadata["num_controls"] == "0"
    np.testing.assert_array_equal(table.time, result.motion.time)
    root = [f"{c}/{s}" for c in osim.root.coordinates for s in ("value", "speed")]
    assert table.labels[:6] == root
    for c in osim.coordinates:   # both legs take the lumped joint's angle, exactly (17 digits)
        np.testing.assert_array_equal(table.column(f"{c.path}/value"), result.motion.q[:, result.motion.joint(c.joint)])
        np.testing.assert_array_equal(table.column(f"{c.path}/speed"), result.motion.v[:, result.motion.joint(c.joint)])
    act = result.outputs.values["muscles_activation"]
    for name in ("vasti", "soleus", "glut_max"):
        for side in "rl":
            np.testing.assert_array_equal(table.column(f"/{name}_{side}/activation"), act[:, result.forces.muscles.index(name)])
    assert len(table.labels) == 6 + 2 * 7 + 18
    assert any("ercspn, intobl, extobl" in n for n in done.notes)


@pytest.mark.slow
def test_root_coordinates_follow_the_pelvis(svj):
    """pelvis_tx/ty = our pelvis origin (x, z); pelvis_tilt: the pelvis is upright at q = 0 and turns by
    root_pitch + ankle + knee + hip about our +y (every joint below it turns about +y), i.e. OpenSim's -z."""
    result, files, _ = svj
    table = read_sto(files["states"])
    human = load_human(ROOT / "urdf" / "svj.urdf")
    model, data = human.pin_model, human.pin_model.createData()
    body = read_opensim_map(ROOT / "urdf" / "svj.urdf").body("/bodyset/pelvis")
    for k in (0, result.n_nodes // 2, result.n_nodes - 1):
        pin.framesForwardKinematics(model, data, result.motion.q[k])
        m = data.oMf[model.getFrameId("pelvis", pin.FrameType.BODY)]
        origin = m.translation + m.rotation @ body.xyz
        assert table.column("/jointset/groundPelvis/pelvis_tx/value")[k] == pytest.approx(origin[0], abs=1e-12)
        assert table.column("/jointset/groundPelvis/pelvis_ty/value")[k] == pytest.approx(origin[2], abs=1e-12)
        q = {n: result.motion.q[k, result.motion.joint(n)] for n in result.motion.joint_names}
        tilt = -(q["root_pitch"] + q["ankle_angle"] + q["knee_angle"] + q["hip_flexion"])
        assert table.column("/jointset/groundPelvis/pelvis_tilt/value")[k] == pytest.approx(tilt, abs=1e-12)


@pytest.mark.slow
def test_controls_are_activations_and_the_trunk_torque(svj):
    result, files, _ = svj
    table = read_sto(files["controls"])
    act = result.outputs.values["muscles_activation"]
    np.testing.assert_array_equal(table.column("/vasti_l"), act[:, result.forces.muscles.index("vasti")])
    trunk = [result.forces.muscles.index(n) for n in ("ercspn", "intobl", "extobl")]
    lumbar = result.motion.joint("lumbar_extension")
    expected = np.einsum("nm,nm->n", result.forces.muscles.moment_arm[:, trunk, lumbar], result.forces.muscles.force[:, trunk])
    np.testing.assert_allclose(table.column("/lumbarAct"), expected, rtol=1e-12, atol=1e-9)
    assert table.labels[-1] == "/lumbarAct" and len(table.labels) == 19


@pytest.mark.slow
def test_dynamics_exports_excitations_and_tendon_states(svj_dynamics):
    result, files, _ = svj_dynamics
    states, controls = read_sto(files["states"]), read_sto(files["controls"])
    np.testing.assert_array_equal(controls.column("/soleus_r"), result.outputs.values["muscles_excitation"][:, result.forces.muscles.index("soleus")])
    tendon = result.outputs.values["muscles_tendon_force"]
    labels = result.outputs.labels["muscles_tendon_force"]
    f_max = load_human(ROOT / "urdf" / "svj.urdf").muscle("vasti").max_isometric_force
    np.testing.assert_allclose(states.column("/vasti_l/normalized_tendon_force"), tendon[:, labels.index("vasti")] / f_max,
                               rtol=1e-15)
    assert [s for s in states.labels if s.endswith("tendon_force")] == [
        "/vasti_r/normalized_tendon_force", "/vasti_l/normalized_tendon_force",
        "/soleus_r/normalized_tendon_force", "/soleus_l/normalized_tendon_force"]


@pytest.mark.slow
def test_tendon_state_follows_the_opensim_muscle_class(svj_dynamics, tmp_path):
    """A map naming Millard2012EquilibriumMuscle for vasti: its tendon state is the fibre length (m), ours;
    an unknown class: no column, a note."""
    result, files, _ = svj_dynamics
    text = (ROOT / "urdf" / "svj.urdf").read_text()
    for side in "rl":
        text = text.replace(f'path="/vasti_{side}" type="DeGrooteFregly2016Muscle"',
                            f'path="/vasti_{side}" type="Millard2012EquilibriumMuscle"')
    text = text.replace('path="/soleus_r" type="DeGrooteFregly2016Muscle"', 'path="/soleus_r" type="Hill1938Muscle"')
    urdf = tmp_path / "svj.urdf"
    urdf.write_text(text)
    done = export_opensim(files["states"].parent.parent / "svj.h5", tmp_path / "out", model_file=urdf)
    table = read_sto(tmp_path / "out" / "svj_states.sto")
    fibre = result.outputs.values["muscles_fiber_length"][:, result.outputs.labels["muscles_fiber_length"].index("vasti")]
    np.testing.assert_array_equal(table.column("/vasti_l/fiber_length"), fibre)
    assert [s for s in table.labels if "soleus" in s and "activation" not in s] == ["/soleus_l/normalized_tendon_force"]
    assert any("/soleus_r (Hill1938Muscle)" in n for n in done.notes)


@pytest.mark.slow
def test_loads_add_up_to_our_contact_wrench(svj):
    """Half the force on each calcn at the centre of pressure under that foot; together our force and
    moment (about the contact frame origin) in OpenSim's ground axes. The .xml names the .mot."""
    result, files, _ = svj
    table = read_sto(files["grf"])
    force = sum(np.column_stack([table.column(f"foot_calcn_{s}_force_v{a}") for a in "xyz"]) for s in "rl")
    np.testing.assert_allclose(force, result.forces.contacts.force[:, 0] @ C, atol=1e-9)
    origin = result.outputs.values["foot_origin"] @ C
    moment = np.zeros_like(force)
    for s in "rl":
        f, p, t = (np.column_stack([table.column(f"foot_calcn_{s}_{k}{a}") for a in "xyz"])
                   for k in ("force_v", "force_p", "torque_"))
        moment += t + np.cross(p - origin, f)
        np.testing.assert_allclose(p[:, 1], 0.0, atol=1e-12)                         # on the floor
        assert np.allclose(p[:, 2], 0.0896, atol=1e-4) == (s == "r")                 # under its foot (z right)
    np.testing.assert_allclose(moment, result.forces.contacts.moment[:, 0] @ C, atol=1e-8)
    loaded = result.forces.contacts.force[:, 0, 2] > 50
    np.testing.assert_allclose(table.column("foot_calcn_r_force_px")[loaded], result.forces.contacts.cop[loaded, 0, 0], atol=1e-12)
    xml = ET.parse(files["external_loads"]).getroot()
    assert xml.findtext("ExternalLoads/datafile") == files["grf"].name
    forces = xml.findall("ExternalLoads/objects/ExternalForce")
    assert [(f.get("name"), f.findtext("applied_to_body"), f.findtext("force_expressed_in_body")) for f in forces] == [
        ("foot_calcn_r", "calcn_r", "ground"), ("foot_calcn_l", "calcn_l", "ground")]
    assert forces[0].findtext("torque_identifier") == "foot_calcn_r_torque_"


@pytest.mark.slow
def test_svja_arms_have_no_opensim_coordinates(svja):
    result, files, done = svja
    table = read_sto(files["states"])
    assert any(n.startswith("joints without an OpenSim coordinate") and "shoulder_elev, elbow_flex" in n for n in done.notes)
    assert not any("shoulder" in s or "elbow" in s or "BIC" in s for s in table.labels)
    assert len(table.labels) == 38


@pytest.mark.slow
def test_scaled_subject_scales_the_root_translations(svj, tmp_path):
    """A result solved for a scaled subject: lengths (pelvis_tx, ty) in the scaled model's units, the factor
    in the header and a note that the OpenSim model needs the same scaling."""
    result, files, _ = svj
    human = load_human(result.provenance.model_path, subject_height=1.706 * 1.1)
    scaled = dataclasses.replace(result, provenance=dataclasses.replace(result.provenance, subject=dict(human.subject)))
    write_result(tmp_path / "big.h5", scaled)
    done = export_opensim(tmp_path / "big.h5", tmp_path / "out")
    table, plain = read_sto(tmp_path / "out" / "big_states.sto"), read_sto(files["states"])
    factor = human.subject["height"] / human.reference["height"]
    assert float(table.metadata["length_scale"]) == pytest.approx(factor, rel=1e-9)
    assert any("scale that model" in n for n in done.notes)
    for label in ("pelvis_tx/value", "pelvis_ty/value"):
        np.testing.assert_allclose(table.column(f"/jointset/groundPelvis/{label}"),
                                   factor * plain.column(f"/jointset/groundPelvis/{label}"), rtol=1e-12, atol=1e-14)


@pytest.mark.slow
def test_moved_joint_origin_moves_the_exported_root(svj, tmp_path):
    """A result whose problem moved an environment joint ([model] joint_origins) exports the motion on the
    moved model. svj's root_x carries only the massless root_x_link: marked environment, its origin moved by
    (dx, 0, dz) carries the whole jumper, so pelvis_tx and pelvis_ty shift by dx and dz, the tilt and the
    speeds stay."""
    result, files, _ = svj
    sets = [*BOUND, 'model.environment=["root_x_link"]', "model.joint_origins.root_x=[0.25, 0.0, 0.1]"]
    text = load_problem(ROOT / "problems" / "svj.toml", intervals=10, overrides=sets).text
    write_result(tmp_path / "moved.h5", dataclasses.replace(result, provenance=dataclasses.replace(result.provenance, problem_text=text)))
    export_opensim(tmp_path / "moved.h5", tmp_path / "out")
    table, plain = read_sto(tmp_path / "out" / "moved_states.sto"), read_sto(files["states"])
    for coordinate, shift in (("pelvis_tx", 0.25), ("pelvis_ty", 0.1), ("pelvis_tilt", 0.0)):
        path = f"/jointset/groundPelvis/{coordinate}"
        np.testing.assert_allclose(table.column(f"{path}/value") - plain.column(f"{path}/value"), shift,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(table.column(f"{path}/speed"), plain.column(f"{path}/speed"), rtol=0, atol=1e-12)


# ------------------------------------------------------------------ bad input
def _err(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_missing_and_foreign_files_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["export", str(tmp_path / "none.h5"), "--opensim", str(out)]) == 2
    assert "not found" in _err(capsys)
    text = tmp_path / "notes.h5"
    text.write_text("not a result")
    assert main(["export", str(text), "--opensim", str(out)]) == 2
    assert "not an HDF5 file" in _err(capsys)
    assert not out.exists()


@pytest.mark.slow
def test_dir_that_is_a_file_exit_2(svj, tmp_path, capsys):
    result, files, _ = svj
    target = tmp_path / "taken"
    target.write_text("x")
    assert main(["export", str(files["states"].parent.parent / "svj.h5"), "--opensim", str(target)]) == 2
    assert "is a file" in _err(capsys) and target.read_text() == "x"


@pytest.mark.slow
def test_model_without_opensim_map_exit_2(svj, tmp_path, capsys):
    result, files, _ = svj
    urdf = tmp_path / "plain.urdf"
    text = (ROOT / "urdf" / "svj.urdf").read_text()
    urdf.write_text(text[:text.index("  <!-- Where joints")] + "</robot>\n")
    out = tmp_path / "out"
    assert main(["export", str(files["states"].parent.parent / "svj.h5"), "--opensim", str(out), "--model", str(urdf)]) == 2
    assert "no <opensim> map" in _err(capsys) and not out.exists()


@pytest.mark.slow
def test_a_failed_write_leaves_nothing(svj, tmp_path, monkeypatch, capsys):
    """The files are renamed into place only once all are written: a failure on the third leaves none."""
    result, files, _ = svj
    written = []
    original = Path.write_text

    def failing(self, text, *args, **kwargs):
        written.append(self)
        if len(written) == 3:
            raise OSError("disk full")
        return original(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", failing)
    assert main(["export", str(files["states"].parent.parent / "svj.h5"), "--opensim", str(tmp_path / "out")]) == 2
    err = _err(capsys)
    assert "cannot write" in err and "disk full" in err
    assert list((tmp_path / "out").iterdir()) == []
    monkeypatch.undo()
    assert main(["export", str(files["states"].parent.parent / "svj.h5"), "--opensim",
                 str(files["states"] / "below")]) == 2        # a folder below a file
    assert "cannot write" in _err(capsys)


@pytest.mark.slow
def test_old_result_names_a_changed_model(svj, tmp_path, capsys):
    """A result whose URDF changed since the solve (sha256 differs): exit 2 with a hint, or --model."""
    result, _, _ = svj
    write_result(tmp_path / "old.h5", dataclasses.replace(result, provenance=dataclasses.replace(result.provenance, model_sha256="0" * 64)))
    assert main(["export", str(tmp_path / "old.h5"), "--opensim", str(tmp_path / "a")]) == 2
    err = _err(capsys)
    assert "content differs" in err and "iid-pin export --model URDF" in err
    assert main(["export", str(tmp_path / "old.h5"), "--opensim", str(tmp_path / "b"),
                 "--model", str(ROOT / "urdf" / "svj.urdf")]) == 0
    assert "sha256 differs" in capsys.readouterr().out and (tmp_path / "b" / "old_states.sto").is_file()


# ------------------------------------------------------------------ OpenSim reads them back
ORACLE = """
import json, sys
import opensim as osim
osim.Logger.setLevelString("error")
args = json.loads(sys.argv[1])
model = osim.Model(args["osim"])
for path in args["compliant"]:
    osim.DeGrooteFregly2016Muscle.safeDownCast(model.updComponent(path)).set_ignore_tendon_compliance(False)
model.setGravity(osim.Vec3(*args["gravity"]))
for comp in model.getComponentsList():          # inverse dynamics with the external loads only
    force = osim.Force.safeDownCast(comp)
    if force is not None:
        force.set_appliesForce(False)
loads = osim.ExternalLoads(args["xml"], True)
model.addModelComponent(loads)
state = model.initSystem()
names = model.getStateVariableNames()
out = {"state_names": [names.get(i) for i in range(names.getSize())]}
out["actuators"] = [label for label in args["control_labels"]
                    if osim.ScalarActuator.safeDownCast(model.getComponent(label)) is not None]
def table(path):
    t = osim.TimeSeriesTable(path)
    return {"labels": list(t.getColumnLabels()), "time": list(t.getIndependentColumn()),
            "data": t.getMatrix().to_numpy().tolist()}
out["tables"] = {k: table(args["files"][k]) for k in ("states", "controls", "grf")}
traj = osim.MocoTrajectory(args["files"]["states"])
out["moco"] = {"states": list(traj.getStateNames()), "controls": list(traj.getControlNames()),
               "time": traj.getTimeMat().tolist(), "values": traj.getStatesTrajectoryMat().tolist()}
traj.insertControlsTrajectory(osim.TimeSeriesTable(args["files"]["controls"]))
out["moco"]["inserted"] = list(traj.getControlNames())
trajectory = osim.StatesTrajectory.createFromStatesTable(model, osim.TimeSeriesTable(args["files"]["states"]),
                                                          False, False)
coords = model.getCoordinateSet()
order = [None] * state.getNU()                   # mobility order: where each coordinate's speed sits in u
for i in range(coords.getSize()):
    state.setU(osim.Vector(state.getNU(), 0.0))
    coords.get(i).setSpeedValue(state, 1.0)
    u = state.getU()
    order[[u.get(j) for j in range(state.getNU())].index(1.0)] = coords.get(i).getAbsolutePathString()
solver = osim.InverseDynamicsSolver(model)
poses = []
for k in range(trajectory.getSize()):
    s = trajectory.get(k)
    model.realizeAcceleration(s)
    rec = {"bodies": {}, "joints": {}}
    for path in args["bodies"]:
        t = osim.Body.safeDownCast(model.getComponent(path)).getTransformInGround(s)
        rec["bodies"][path] = [[t.p()[i] for i in range(3)], [[t.R().get(i, j) for j in range(3)] for i in range(3)]]
    for name in args["joints"]:
        p = model.getJointSet().get(name).getParentFrame().getPositionInGround(s)
        rec["joints"][name] = [p[i] for i in range(3)]
    c, v = model.calcMassCenterPosition(s), model.calcMassCenterVelocity(s)
    rec["com"], rec["com_velocity"] = [c[i] for i in range(3)], [v[i] for i in range(3)]
    udot = osim.Vector(len(order), 0.0)
    for i, path in enumerate(order):
        udot.set(i, args["udot"][k][path])
    tau = solver.solve(s, udot)
    rec["tau"] = {path: tau.get(i) for i, path in enumerate(order)}
    poses.append(rec)
out["poses"] = poses
external = {}
for i in range(loads.getSize()):
    ef = loads.get(i)
    rec = {"body": ef.get_applied_to_body(), "force": [], "point": [], "torque": []}
    for t in out["tables"]["grf"]["time"]:
        for key, fn in (("force", ef.getForceAtTime), ("point", ef.getPointAtTime), ("torque", ef.getTorqueAtTime)):
            x = fn(t)
            rec[key].append([x[j] for j in range(3)])
    external[ef.getName()] = rec
out["external"] = external
with open(args["out"], "w") as f:          # not stdout: SWIG prints leak warnings there at exit
    json.dump(out, f)
"""


def _opensim(result, files, compliant=()):
    nodes, osim = _ours(result)
    answer = files["states"].parent / "opensim_answer.json"
    args = {"out": str(answer), "osim": str(OSIM), "gravity": list(C.T @ result.provenance.gravity), "xml": str(files["external_loads"]),
            "files": {k: str(files[k]) for k in ("states", "controls", "grf")},
            "compliant": list(compliant), "control_labels": read_sto(files["controls"]).labels,
            "bodies": [b.path for b in osim.bodies], "joints": sorted({n for node in nodes for n in node["joints"]}),
            "udot": [n["udot"] for n in nodes]}
    proc = subprocess.run([sys.executable, "-c", ORACLE, json.dumps(args)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(answer.read_text()), nodes, osim


def _check_with_opensim(result, files, compliant=(), whole_body=True):
    """The OpenSim checks shared by the variants; returns the worst differences (for the docs)."""
    out, nodes, osim = _opensim(result, files, compliant)
    ours = {k: read_sto(files[k]) for k in ("states", "controls", "grf")}
    for key, table in ours.items():                    # TimeSeriesTable reads every file, values exact
        assert out["tables"][key]["labels"] == table.labels
        np.testing.assert_array_equal(out["tables"][key]["time"], table.time)
        np.testing.assert_array_equal(np.array(out["tables"][key]["data"]), table.data)
    assert set(ours["states"].labels) == set(out["state_names"])   # all of the model's states, nothing else
    assert out["moco"]["states"] == ours["states"].labels and out["moco"]["controls"] == []
    assert out["moco"]["inserted"] == ours["controls"].labels
    np.testing.assert_array_equal(np.array(out["moco"]["values"]), ours["states"].data)
    assert out["actuators"] == ours["controls"].labels   # every control is an actuator of the model
    worst = {"body": 0.0, "rotation": 0.0, "joint": 0.0, "com": 0.0, "com_velocity": 0.0, "pelvis_residual": 0.0,
             "torque": 0.0, "load": 0.0}
    for k, (theirs, mine) in enumerate(zip(out["poses"], nodes)):
        for path, (p, r) in theirs["bodies"].items():
            worst["body"] = max(worst["body"], np.abs(np.array(p) - mine["bodies"][path][0]).max())
            worst["rotation"] = max(worst["rotation"], np.abs(np.array(r) - mine["bodies"][path][1]).max())
        for name, p in theirs["joints"].items():          # sagittal: our joint centres are in the mid-plane
            worst["joint"] = max(worst["joint"], np.abs(np.array(p)[:2] - mine["joints"][name][:2]).max())
        if whole_body:
            worst["com"] = max(worst["com"], np.abs(np.array(theirs["com"]) - C.T @ result.motion.com_position[k]).max())
            worst["com_velocity"] = max(worst["com_velocity"],
                                        np.abs(np.array(theirs["com_velocity"]) - C.T @ result.motion.com_velocity[k]).max())
            tau = theirs["tau"]
            worst["pelvis_residual"] = max(worst["pelvis_residual"],
                                           *(abs(tau[c]) for c in osim.root.coordinates))
            for joint in ("ankle_angle", "knee_angle", "hip_flexion", "lumbar_extension"):
                total = sum(tau[c.path] for c in osim.coordinates if c.joint == joint)
                j = result.motion.joint(joint)
                mine_tau = result.forces.tau_total[k, j] - result.forces.tau_contact[k, j]
                worst["torque"] = max(worst["torque"], abs(total - mine_tau))
    grf = ours["grf"]
    for name, rec in out["external"].items():
        for key, col in (("force", "force_v"), ("point", "force_p"), ("torque", "torque_")):
            mine = np.column_stack([grf.column(f"{name}_{col}{a}") for a in "xyz"])
            worst["load"] = max(worst["load"], np.abs(np.array(rec[key]) - mine).max())
    return worst


@pytest.mark.slow
@pytest.mark.skipif(not HAS_OPENSIM, reason="opensim is not installed")
def test_opensim_reads_the_jump_and_puts_the_bodies_where_we_do(svj):
    result, files, _ = svj
    worst = _check_with_opensim(result, files)
    print("svj, worst |OpenSim - ours|:", {k: f"{v:.1e}" for k, v in worst.items()})
    assert worst["body"] < 1e-9 and worst["rotation"] < 1e-9 and worst["joint"] < 1e-9
    assert worst["com"] < 1e-9 and worst["com_velocity"] < 1e-9
    assert worst["load"] < 1e-9
    body_weight = result.summary.values["body_weight"]
    assert worst["pelvis_residual"] < 1e-6 * body_weight and worst["torque"] < 1e-6 * body_weight


@pytest.mark.slow
@pytest.mark.skipif(not HAS_OPENSIM, reason="opensim is not installed")
def test_opensim_reads_excitations_and_tendon_states(svj_dynamics):
    result, files, _ = svj_dynamics
    worst = _check_with_opensim(result, files, compliant=["/vasti_r", "/vasti_l", "/soleus_r", "/soleus_l"])
    assert worst["body"] < 1e-9 and worst["com"] < 1e-9 and worst["load"] < 1e-9


@pytest.mark.slow
@pytest.mark.skipif(not HAS_OPENSIM, reason="opensim is not installed")
def test_opensim_places_the_svja_legs_and_trunk(svja):
    """SVJA on 2D_gait (no arms there): the bodies and joint centres still match ours."""
    result, files, _ = svja
    worst = _check_with_opensim(result, files, whole_body=False)
    assert worst["body"] < 1e-9 and worst["rotation"] < 1e-9 and worst["joint"] < 1e-9 and worst["load"] < 1e-9


# ------------------------------------------------------------------ the <opensim> map
def test_map_round_trips_and_scales(tmp_path):
    from iid_pin.opensim.mapping import opensim_map_lines

    osim = read_opensim_map(ROOT / "urdf" / "svja.urdf")
    assert osim.model == "2D_gait" and osim.file == "sources/2D_gait.osim" and osim.root.type == "PlanarJoint"
    np.testing.assert_array_equal(osim.rotation, C)
    assert {b.link for b in osim.bodies} == {"pelvis", "torso", "thigh", "shank", "foot"}   # no arms in 2D_gait
    assert sum(b.load_share for b in osim.bodies if b.link == "foot") == 1.0
    urdf = tmp_path / "m.urdf"
    urdf.write_text("<robot name='m'>\n" + "\n".join(opensim_map_lines(osim.scaled(2.0))) + "\n</robot>\n")
    back = read_opensim_map(urdf)
    assert back.length_scale == 2.0 and back.coordinates == osim.coordinates and back.muscles == osim.muscles
    np.testing.assert_allclose(back.body("/bodyset/toes_r").xyz, 2 * osim.body("/bodyset/toes_r").xyz, rtol=1e-9)   # the file's 10 digits


@pytest.mark.parametrize("change,key,words", [
    ('rotation="1 0 0 0 0 -1 0 1 0"', "opensim", "rotation"),
    ('type="PlanarJoint"', "opensim root", "FreeJoint"),
    ('xyz="0 0 0" load_share="1"', "opensim body 1", "xyz"),
    ('body="/bodyset/pelvis"', "opensim root", "no <body> entry"),
])
def test_malformed_map_is_a_user_error(tmp_path, change, key, words):
    from iid_pin.base.errors import UserError

    bad = {'rotation="1 0 0 0 0 -1 0 1 0"': 'rotation="1 0 0 0 1 0 0 0 -1"', 'type="PlanarJoint"': 'type="FreeJoint"',
           'xyz="0 0 0" load_share="1"': 'xyz="0 0" load_share="1"', 'body="/bodyset/pelvis"': 'body="/bodyset/hips"'}
    text = (ROOT / "urdf" / "svj.urdf").read_text()
    assert change in text
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(text.replace(change, bad[change], 1))
    with pytest.raises(UserError) as exc:
        read_opensim_map(urdf)
    assert exc.value.key == key and words in str(exc.value)
