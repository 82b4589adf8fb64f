"""3D playback: scene geometry from a URDF + Result, model lookup, the localhost server, real-time play,
and the static HTML page rendered in headless Chromium."""

import argparse
import os
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from matplotlib.image import imread

from iid_pin.base.errors import UserError
from iid_pin.io.hdf5 import write_result
from iid_pin.result import Contacts, Forces, Motion, Muscles, Provenance, Result, Solve, file_sha256, units_from_model
from iid_pin.viz import command, geometry, playback

MUSCLE_ATTRS = ('optimal_fiber_length="0.1" tendon_slack_length="0.2" pennation_angle="0" '
                'max_contraction_velocity="10"')


def _link(name, mass=0.0, com=(0, 0, 0)):
    if not mass:
        return f'<link name="{name}"/>'
    return (f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/><mass value="{mass}"/>'
            f'<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name, kind, parent, child, xyz=(0, 0, 0), axis=(0, 1, 0)):
    extra = "" if kind == "fixed" else (f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
                                        '<limit lower="-3" upper="3" effort="1000" velocity="100"/>')
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>{extra}</joint>')


def _muscle(name, fmax, *points):
    pts = "".join(f'<point link="{link}" xyz="{x} {y} {z}"/>' for link, (x, y, z) in points)
    return f'<muscle name="{name}" max_isometric_force="{fmax}" {MUSCLE_ATTRS}>{pts}</muscle>'


def tiny_jumper_urdf() -> str:
    """A mesh-less sagittal jumper (root at the foot, as in the project's models) with three muscles."""
    return "\n".join([
        '<robot name="tiny">', '<iid_reference height="1.0" mass="66"/>',
        _link("world"), _link("root_x_link"), _link("root_z_link"),
        _link("foot", 2.0, (0.05, 0, 0.03)), _link("heel"), _link("toe"), _link("shank", 7.0, (0, 0, 0.2)),
        _link("thigh", 16.0, (0, 0, 0.2)), _link("pelvis", 11.0, (0, 0, 0.05)),
        _link("torso", 30.0, (0, 0, 0.3)),
        _joint("root_x", "prismatic", "world", "root_x_link", axis=(1, 0, 0)),
        _joint("root_z", "prismatic", "root_x_link", "root_z_link", axis=(0, 0, 1)),
        _joint("root_pitch", "revolute", "root_z_link", "foot"),
        _joint("heel_joint", "fixed", "foot", "heel", (-0.05, 0, 0)),
        _joint("toe_joint", "fixed", "foot", "toe", (0.16, 0, 0)),
        _joint("ankle_angle", "revolute", "foot", "shank", (0, 0, 0.08)),
        _joint("knee_angle", "revolute", "shank", "thigh", (0, 0, 0.43)),
        _joint("hip_flexion", "revolute", "thigh", "pelvis", (0, 0, 0.42)),
        _joint("lumbar_extension", "revolute", "pelvis", "torso", (0, 0, 0.1)),
        "<muscles>",
        _muscle("soleus", 5000, ("shank", (-0.02, 0, 0.3)), ("foot", (-0.05, 0, 0.03))),
        _muscle("vasti", 9000, ("thigh", (0.03, 0, 0.2)), ("thigh", (0.05, 0, 0.02)),
                ("shank", (0.05, 0, 0.37))),
        _muscle("gluteus", 3000, ("pelvis", (-0.06, 0, 0.05)), ("thigh", (-0.05, 0, 0.35))),
        "</muscles>", "</robot>"])


def jump_result(urdf_path: Path, n: int = 26, duration: float = 0.5) -> Result:
    """A squat-to-extension motion of the tiny jumper with consistent COM, muscle and contact data."""
    model = pin.buildModelFromUrdf(str(urdf_path))
    data = model.createData()
    t = np.linspace(0.0, duration, n)
    s = t / duration
    names = [model.names[j] for j in range(1, model.njoints)]
    col = {name: i for i, name in enumerate(names)}
    q = np.zeros((n, model.nq))
    q[:, col["ankle_angle"]] = 0.6 * (1 - s)
    q[:, col["knee_angle"]] = -1.4 * (1 - s)
    q[:, col["hip_flexion"]] = 1.2 * (1 - s)
    v = np.gradient(q, t, axis=0)
    a = np.gradient(v, t, axis=0)
    com = np.array([pin.centerOfMass(model, data, qi) for qi in q])
    mass = pin.computeTotalMass(model)
    strength = np.tile([5000.0, 9000.0, 3000.0], (n, 1))
    force = np.zeros((n, 1, 3))
    force[:, 0, 2] = mass * 9.81 * (1 + np.sin(np.pi * s))
    force[:, 0, 0] = 50 * s
    force[-1] = 0.0  # take-off: no force, no COP
    cop = np.zeros((n, 1, 3))
    cop[:, 0, 0] = 0.02 + 0.08 * s
    cop[-1] = np.nan
    units, _ = units_from_model(model)
    zeros = np.zeros((n, model.nv))
    muscles = Muscles(names=["soleus", "vasti", "gluteus"], force=strength * np.stack([s, s ** 2, 1 - s], axis=1),
                      strength=strength, length=np.full((n, 3), 0.3), moment_arm=np.zeros((n, 3, model.nv)))
    contacts = Contacts(names=["foot"], force=force, moment=np.zeros((n, 1, 3)), cop=cop)
    return Result(motion=Motion(time=t, joint_names=names, joint_units=units, q=q, v=v, a=a, com_position=com,
                                com_velocity=np.gradient(com, t, axis=0)),
                  forces=Forces(tau_muscle=zeros, tau_contact=zeros, tau_reserve=zeros, muscles=muscles,
                                contacts=contacts),
                  solve=Solve(objective=-1.25, objective_terms={"jump_height": -1.3, "reserve": 0.05}),
                  provenance=Provenance(model_path=str(urdf_path), model_sha256=file_sha256(urdf_path))).validate()


@pytest.fixture(scope="module")
def jumper(tmp_path_factory):
    folder = tmp_path_factory.mktemp("jumper")
    urdf = folder / "tiny.urdf"
    urdf.write_text(tiny_jumper_urdf())
    result = jump_result(urdf)
    model, muscles = geometry.load_model(urdf)
    scene = geometry.build_scene(model, urdf, result, muscles=muscles, fps=30)
    return urdf, result, model, scene


def _track(scene, path):
    return next(t for t in scene.tracks if t.path == path)


# ----------------------------------------------------------------------------------------------- geometry
def test_capsules_span_the_segments_of_a_meshless_model(jumper):
    _, _, _, scene = jumper
    shafts = {p.path: p for p in scene.parts if p.path.endswith("/shaft") and p.path.startswith("links/")}
    # shank: from the ankle to the knee joint, 0.43 m; thigh 0.42 m; foot to heel, toe and ankle
    assert shafts["links/shank/capsule0/shaft"].shape.size[1] == pytest.approx(0.43)
    np.testing.assert_allclose(shafts["links/shank/capsule0/shaft"].placement[:3, 3], [0, 0, 0.215])
    assert shafts["links/thigh/capsule0/shaft"].shape.size[1] == pytest.approx(0.42)
    foot = sorted(round(p.shape.size[1], 6) for k, p in shafts.items() if k.startswith("links/foot/"))
    assert foot == [0.05, 0.08, 0.16]
    # the torso is a leaf: a capsule to twice its COM (0.3 m up)
    assert shafts["links/torso/capsule0/shaft"].shape.size[1] == pytest.approx(0.6)
    # massless root links get nothing
    assert not any(p.path.startswith("links/root_") for p in scene.parts)
    # thicker for longer segments, within the bone-like range
    radius = {k: p.shape.size[0] for k, p in shafts.items()}
    assert radius["links/foot/capsule0/shaft"] < radius["links/thigh/capsule0/shaft"] <= 0.035


def test_link_tracks_follow_the_kinematics(jumper):
    _, result, model, scene = jumper
    data = model.createData()
    track = _track(scene, "links/thigh")
    i = 7  # a frame time that is not a node time
    k = np.searchsorted(result.motion.time, scene.times[i]) - 1
    u = (scene.times[i] - result.motion.time[k]) / (result.motion.time[k + 1] - result.motion.time[k])
    pin.framesForwardKinematics(model, data, (1 - u) * result.motion.q[k] + u * result.motion.q[k + 1])
    oMf = data.oMf[model.getFrameId("thigh", pin.FrameType.BODY)]
    np.testing.assert_allclose(track.position[i], oMf.translation, atol=1e-12)
    np.testing.assert_allclose(pin.Quaternion(*track.quaternion[i][[3, 0, 1, 2]]).matrix(), oMf.rotation,
                               atol=1e-12)


def test_muscles_run_through_their_points_coloured_by_f_over_n(jumper):
    _, result, model, scene = jumper
    data = model.createData()
    pin.framesForwardKinematics(model, data, result.motion.q[-1])
    world = {name: data.oMf[model.getFrameId(name, pin.FrameType.BODY)] for name in ("thigh", "shank")}
    a = world["thigh"].act(np.array([0.05, 0, 0.02]))
    b = world["shank"].act(np.array([0.05, 0, 0.37]))
    seg = _track(scene, "muscles/vasti/1")  # second segment of vasti: thigh via point -> shank insertion
    np.testing.assert_allclose(seg.position[-1], a, atol=1e-12)
    assert seg.scale[-1, 1] == pytest.approx(np.linalg.norm(b - a))
    y_axis = pin.Quaternion(*seg.quaternion[-1][[3, 0, 1, 2]]).matrix()[:, 1]
    np.testing.assert_allclose(y_axis, (b - a) / np.linalg.norm(b - a), atol=1e-9)
    levels = [_track(scene, f"muscles/vasti/1/f{k}").visible for k in range(8)]
    assert np.all(np.sum(levels, axis=0) == 1)  # exactly one colour shown per frame
    # vasti f/N = s^2: relaxed at the start (lowest colour), at its strength at take-off (highest)
    assert levels[0][0] and levels[7][-1]
    # soleus f/N = s rises monotonically through the colour levels
    shown = np.argmax([_track(scene, f"muscles/soleus/0/f{k}").visible for k in range(8)], axis=0)
    assert np.all(np.diff(shown) >= 0) and shown[0] == 0 and shown[-1] == 7


def test_force_arrow_at_the_cop_hidden_without_contact(jumper):
    _, result, model, scene = jumper
    arrow = _track(scene, "contacts/foot")
    assert arrow.visible[:-1].all() and not arrow.visible[-1]  # take-off frame: no force
    np.testing.assert_allclose(arrow.position[0], result.forces.contacts.cop[0, 0])
    direction = pin.Quaternion(*arrow.quaternion[0][[3, 0, 1, 2]]).matrix()[:, 1]
    f0 = result.forces.contacts.force[0, 0]
    np.testing.assert_allclose(direction, f0 / np.linalg.norm(f0), atol=1e-9)
    weight = pin.computeTotalMass(model) * 9.81  # 66 kg
    assert arrow.scale[0, 1] == pytest.approx(geometry.ARROW_LENGTH_PER_BODY_WEIGHT * np.linalg.norm(f0) / weight)
    com = _track(scene, "com")
    np.testing.assert_allclose(com.position[0], result.motion.com_position[0])
    np.testing.assert_allclose(com.position[-1], result.motion.com_position[-1])
    assert _track(scene, "com_floor").position[:, 2] == pytest.approx(0.0)
    assert any(p.path == "floor/box" for p in scene.parts)


def test_meshes_of_a_urdf_are_used(tmp_path):
    import importlib.metadata
    dist = importlib.metadata.distribution("example-robot-data")
    urdf = next((Path(dist.locate_file(f)) for f in dist.files or []
                 if str(f).endswith("human_description/robots/human.urdf")), None)
    if urdf is None or not urdf.is_file():
        pytest.skip("example-robot-data's human.urdf is not installed")
    model, muscles = geometry.load_model(urdf)
    visuals, warnings = geometry.read_visuals(urdf)
    assert warnings == [] and muscles == []
    parts, nodes = geometry.link_parts(model, visuals)
    meshes = [p for p in parts if p.shape.kind == "mesh"]
    assert len(meshes) >= 15 and all(Path(p.shape.mesh_file).is_file() for p in meshes)
    assert any(p.path.startswith("links/left_upperleg/visual") for p in meshes)
    # URDF mesh scale is carried by the placement
    assert np.linalg.norm(meshes[0].placement[:3, 0]) < 0.1
    # virtual (massless, zero-length) links get no geometry
    assert not any(p.path.startswith("links/left_upperleg_virtual/") for p in parts)


# ----------------------------------------------------------------------------------------------- model lookup
def test_moved_result_finds_its_model_next_to_it(jumper, tmp_path):
    urdf, result, _, _ = jumper
    moved = tmp_path / "moved"
    moved.mkdir()
    shutil.copy(urdf, moved / "tiny.urdf")
    gone = replace(result, provenance=replace(result.provenance, model_path=str(tmp_path / "nowhere" / "tiny.urdf")))
    write_result(moved / "run.h5", gone)
    assert geometry.locate_model(gone, moved / "run.h5") == moved / "tiny.urdf"
    # a file with the right name but other content is not accepted, and the error says so
    (moved / "tiny.urdf").write_text(tiny_jumper_urdf().replace("0.43", "0.44"))
    with pytest.raises(UserError) as err:
        geometry.locate_model(gone, moved / "run.h5")
    assert "tiny.urdf" in str(err.value) and "differs" in str(err.value) and err.value.key == "model_path"
    os.remove(moved / "tiny.urdf")
    with pytest.raises(UserError, match="tiny.urdf.*not found"):
        geometry.locate_model(gone, moved / "run.h5")


def test_a_result_for_a_scaled_subject_is_drawn_scaled(jumper):
    urdf, result, _, _ = jumper
    tall = replace(result, provenance=replace(result.provenance, subject={"height": 1.5, "mass": 80.0}))  # the URDF's reference is 1.0 m, 66 kg
    scene = geometry.load_scene(tall, urdf)
    shank = next(p for p in scene.parts if p.path == "links/shank/capsule0/shaft")
    assert shank.shape.size[1] == pytest.approx(1.5 * 0.43)
    vasti = next(t for t in scene.tracks if t.path == "muscles/vasti/0")  # thigh origin -> via, both scaled
    assert vasti.scale[0, 1] == pytest.approx(1.5 * np.hypot(0.02, 0.18))


def test_stored_joint_origins_move_the_drawn_bodies(jumper):
    """The problem text a result stores moved root_x (its massless link marked environment): every body is
    drawn shifted by the joint's new origin."""
    urdf, result, _, scene = jumper
    text = '[model]\nenvironment = ["root_x_link"]\njoint_origins = { root_x = [0.25, 0.0, 0.1] }\n'
    moved = geometry.load_scene(replace(result, provenance=replace(result.provenance, problem_text=text)), urdf)
    for link in ("foot", "thigh", "torso"):
        shift = _track(moved, f"links/{link}").position - _track(scene, f"links/{link}").position
        np.testing.assert_allclose(shift, np.tile([0.25, 0.0, 0.1], (len(shift), 1)), rtol=0, atol=1e-12)


def test_result_of_another_model_is_rejected(jumper, tmp_path):
    urdf, result, model, _ = jumper
    wrong = replace(result, motion=replace(result.motion, joint_names=[n.replace("knee_angle", "knee") for n in result.motion.joint_names]))
    with pytest.raises(UserError, match="joint names"):
        geometry.build_scene(model, urdf, wrong)


# ----------------------------------------------------------------------------------------------- server, live play
def _listening(port: int) -> list[str]:
    """Local addresses (hex ip) of TCP sockets listening on `port`, from /proc/net/tcp{,6}."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            ip, hexport = fields[1].split(":")
            if int(hexport, 16) == port and fields[3] == "0A":  # state LISTEN
                found.append(ip)
    return found


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="needs Linux /proc/net/tcp")
def test_server_listens_on_localhost_only():
    with playback.LocalServer() as server:
        web_port = int(re.search(r":(\d+)/", server.web_url).group(1))
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert server.web_url.startswith("http://127.0.0.1:")
        for port in (web_port, zmq_port):
            assert _listening(port) == ["0100007F"], f"port {port} listens on {_listening(port)}"


class _Recorder:
    """Stands in for a meshcat Visualizer: records set_transform calls per path."""

    def __init__(self, log, path=""):
        self.log, self.path = log, path

    def __getitem__(self, key):
        return _Recorder(self.log, f"{self.path}/{key}")

    def set_transform(self, matrix):
        self.log.append((self.path, matrix))


def test_play_keeps_real_time_and_skips_late_frames(jumper):
    _, _, _, scene = jumper
    clock = {"t": 0.0}
    log = []
    sent = playback.play(_Recorder(log), scene, speed=0.5, clock=lambda: clock["t"],
                         sleep=lambda dt: clock.__setitem__("t", clock["t"] + dt))
    assert sent == scene.times.size
    assert clock["t"] == pytest.approx(scene.times[-1] / 0.5)  # half speed: twice the motion time
    # a slow link: each frame costs 0.1 s of sending, so most frames are dropped to stay in time
    clock["t"] = 0.0

    def slow_sleep(dt):
        clock["t"] += dt + 0.1
    sent = playback.play(_Recorder([]), scene, speed=1.0, clock=lambda: clock["t"], sleep=slow_sleep)
    assert 2 <= sent <= 7 and clock["t"] < scene.times[-1] + 0.3


def test_live_viewer_receives_the_scene(jumper):
    _, _, _, scene = jumper
    with playback.LocalServer() as server:
        vis = server.visualizer()
        try:
            playback.send_scene(vis, scene)
            assert playback.play(vis, scene, speed=20.0) >= 2
            page = vis.static_html()  # the server holds the scene a browser would get
        finally:
            playback.close_visualizer(vis)
    assert page.count("fetch(") > len(scene.parts)


# ----------------------------------------------------------------------------------------------- static HTML
@pytest.fixture(scope="module")
def html_page(jumper, tmp_path_factory):
    _, _, _, scene = jumper
    out = tmp_path_factory.mktemp("html") / "jump.html"
    lines = []
    playback.export_html(scene, out, title="tiny jump", progress=lines.append)
    return out, lines


def test_static_html_is_self_contained(html_page):
    out, lines = html_page
    text = out.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)  # every script is inline
    assert not re.search(r"""<link[^>]*href\s*=\s*["']?(https?:)?//""", text, re.I)
    assert not re.search(r"""\bsrc\s*=\s*["'](https?:)?//""", text, re.I)
    assert "<title>tiny jump</title>" in text and "new MeshCat.Viewer" in text
    assert text.count('fetch("data:application/octet-binary;base64,') > 50
    assert any("objects:" in line for line in lines) and any(line.startswith("wrote") for line in lines)
    assert [p.name for p in out.parent.iterdir()] == ["jump.html"]  # atomic write: no temporary left


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def _screenshot(browser: str, url: str, out: Path, profile: Path) -> np.ndarray:
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", "--window-size=800,600", "--virtual-time-budget=3000",
           f"--screenshot={out}", url]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    assert out.is_file(), f"chromium wrote no screenshot for {url}"
    return imread(out)[..., :3]


def _model_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of saturated pixels: the model (blue segments, coloured muscles, green arrow, orange COM);
    the background, floor, grid and GUI bar are all grey."""
    hi, lo = image.max(axis=2), image.min(axis=2)
    return (hi - lo) > 0.25


@pytest.mark.skipif(_chromium() is None, reason="chromium is not installed (apt-get install chromium "
                                                 "chromium-driver); cannot render the static page")
def test_static_html_renders_and_animates_in_headless_chromium(html_page, jumper, tmp_path):
    out, _ = html_page
    _, result, _, _ = jumper
    browser = _chromium()
    start = _screenshot(browser, out.as_uri() + "#t=0", tmp_path / "start.png", tmp_path / "profile")
    end = _screenshot(browser, out.as_uri() + f"#t={result.motion.final_time - 0.05:.3f}", tmp_path / "end.png",
                      tmp_path / "profile")
    for image in (start, end):
        assert image.std() > 0.02
        assert _model_pixels(image).mean() > 0.003, "the model is not drawn"
    changed = np.abs(start - end).max(axis=2) > 0.1
    assert changed.mean() > 0.003, "the two animation times show the same picture"
    # the squat is lower than the extended posture: model pixels reach higher up at the end
    rows_start = np.nonzero(_model_pixels(start).any(axis=1))[0]
    rows_end = np.nonzero(_model_pixels(end).any(axis=1))[0]
    assert rows_end.min() < rows_start.min() - 20


# ----------------------------------------------------------------------------------------------- commands
@pytest.mark.slow
def test_play_and_plot_commands(jumper, tmp_path, capsys):
    urdf, result, _, _ = jumper
    h5 = write_result(tmp_path / "jump.h5", result)
    parser = command.add_play_arguments(argparse.ArgumentParser())
    args = parser.parse_args([str(h5), "--html", str(tmp_path / "jump.html"), "--speed", "0.5", "--loop"])
    assert command.run_play(args) == 0
    assert (tmp_path / "jump.html").stat().st_size > 100_000
    assert f"model: {urdf}" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        parser.parse_args([str(h5), "--speed", "0"])
    args = command.add_plot_arguments(argparse.ArgumentParser()).parse_args([str(h5)])
    assert command.run_plot(args) == 0
    assert len(list((tmp_path / "jump_plots").glob("*.png"))) == 6   # joints, COM, GRF, muscles, chatter, objective
    # a result whose model cannot be found: a UserError naming the file
    lost = write_result(tmp_path / "lost.h5", replace(result, provenance=replace(result.provenance, model_path="/nonexistent/lost_model.urdf")))
    with pytest.raises(UserError, match="lost_model.urdf"):
        command.run_play(parser.parse_args([str(lost), "--html", str(tmp_path / "x.html")]))


@pytest.mark.skipif(_chromium() is None, reason="chromium is not installed (apt-get install chromium "
                                                 "chromium-driver); cannot open the live viewer")
def test_live_playback_starts_when_a_browser_connects(jumper, tmp_path):
    import threading
    _, _, _, scene = jumper
    browser, shot, lines, outcome = _chromium(), tmp_path / "live.png", [], {}

    def progress(line):
        lines.append(line)
        match = re.search(r"(http://127\.0\.0\.1:\d+/static/)", line)
        if match and "url" not in outcome:  # the first line with the URL: open it like a user would
            outcome["url"] = match.group(1)
            threading.Thread(target=_screenshot, args=(browser, match.group(1), shot, tmp_path / "p"),
                             daemon=True).start()

    def run():
        outcome["sent"] = playback.play_live(scene, speed=2.0, hold=False, progress=progress)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout=90)
    assert not worker.is_alive(), f"live playback did not finish: {lines}"
    assert outcome["sent"] >= 2 and any(line.startswith("playing") for line in lines)
    for _ in range(600):  # the screenshot thread may still be writing (chromium takes long on a loaded machine)
        if shot.is_file():
            break
        threading.Event().wait(0.2)
    assert _model_pixels(imread(shot)[..., :3]).mean() > 0.003
