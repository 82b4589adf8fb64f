"""Meshcat playback of a Scene: a live viewer on 127.0.0.1 played in real time, and static HTML export.

meshcat's own server (``meshcat-server``, or ``meshcat.Visualizer()`` without a zmq_url) binds its ZeroMQ
socket to 127.0.0.1 but its web server to *all* interfaces (tornado's ``listen(port)`` with no address).
`LocalServer` runs the same bridge in a subprocess with the web server bound to 127.0.0.1 only; the
Visualizer connects to it by zmq_url and never starts a server of its own.
"""

from __future__ import annotations

import contextlib
import html as html_lib
import io
import math
import os
import select
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from iid_pin.viz.geometry import Part, Scene, Track

HOST = "127.0.0.1"
#: Scene path under which everything of a Scene is drawn.
ROOT = "iid_pin"
#: Colours of the page background (top, bottom).
BACKGROUND = ((0.96, 0.96, 0.97), (0.78, 0.80, 0.84))
#: Scale used to hide a node in live playback (a zero scale would not decompose).
_HIDDEN = 1e-6


# ----------------------------------------------------------------------------------------------- server
class LocalServer:
    """A meshcat server subprocess bound to 127.0.0.1 (web and zmq). Use as a context manager."""

    def __init__(self, timeout: float = 30.0):
        self._log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen([sys.executable, "-u", "-m", "iid_pin.viz.playback", "--serve"],
                                     stdout=subprocess.PIPE, stderr=self._log, stdin=subprocess.DEVNULL,
                                     start_new_session=True)
        urls = self._read_urls(("zmq_url", "web_url"), timeout)
        self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]

    def _read_urls(self, keys: tuple[str, ...], timeout: float) -> dict[str, str]:
        """Read ``key=value`` lines from the server's stdout until every key is seen (or fail)."""
        fd = self.proc.stdout.fileno()
        deadline = time.monotonic() + timeout
        buffer, found = b"", {}
        while len(found) < len(keys) and time.monotonic() < deadline:
            if os.name == "posix":  # do not block past the deadline on a server that prints nothing
                ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0.0))
                if not ready:
                    break
            chunk = os.read(fd, 4096)
            if not chunk:  # the server exited
                break
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                if key in keys:
                    found[key] = value
        if len(found) == len(keys):
            return found
        self._log.seek(0)
        err = self._log.read().decode("utf-8", "replace")[-2000:]
        self.close()
        raise RuntimeError(f"the meshcat server did not start (printed {sorted(found)} of {list(keys)}): {err}")

    def visualizer(self):
        """A meshcat.Visualizer connected to this server (meshcat's own URL banner is suppressed)."""
        import meshcat
        with contextlib.redirect_stdout(io.StringIO()):
            return meshcat.Visualizer(zmq_url=self.zmq_url)

    def close(self) -> None:
        """Stop the server subprocess."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc.stdout.close()
        self._log.close()

    def __enter__(self) -> "LocalServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve() -> None:
    """Subprocess entry point: run meshcat's zmq/websocket bridge with everything bound to 127.0.0.1."""
    import tornado.ioloop
    import tornado.websocket
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LocalBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_on_localhost(port, **kwargs):
                kwargs["address"] = HOST
                return listen(port, **kwargs)

            app.listen = listen_on_localhost
            return app

        def wait_for_websockets(self):
            # meshcat replies on the raw socket from a timer; the ZMQStream then misses the next request
            # (zmq's edge-triggered descriptor) and the viewer hangs on its first command after wait()
            if self.websocket_pool:
                self.zmq_stream.send(b"ok")
            else:
                self.ioloop.call_later(0.1, self.wait_for_websockets)

        def forward_to_websockets(self, frames):
            # meshcat's version raises on a browser tab that is closing, and the viewer then waits forever
            # for the reply that never comes; skip such sockets instead
            _, _, data = frames
            for websocket in list(self.websocket_pool):
                try:
                    websocket.write_message(data, binary=True)
                except tornado.websocket.WebSocketClosedError:
                    pass

    bridge = LocalBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    parent = os.getppid()

    def stop_if_orphaned():  # the viewer process died without stopping us (e.g. SIGKILL, SIGTERM)
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, 1000).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


def close_visualizer(vis) -> None:
    """Close the visualizer's zmq socket without waiting for unsent messages."""
    vis.window.zmq_socket.close(linger=0)


# ----------------------------------------------------------------------------------------------- scene
def _meshcat_object(part: Part):
    import meshcat.geometry as g
    shape = part.shape
    color = int(round(part.color[0] * 255)) << 16 | int(round(part.color[1] * 255)) << 8 | int(
        round(part.color[2] * 255))
    material = g.MeshPhongMaterial(color=color, opacity=part.color[3], transparent=part.color[3] < 1.0)
    if shape.kind == "box":
        geom = g.Box(list(shape.size))
    elif shape.kind == "sphere":
        geom = g.Sphere(shape.size[0])
    elif shape.kind == "cylinder":
        geom = g.Cylinder(shape.size[1], radius=shape.size[0])
    elif shape.kind == "cone":
        geom = g.Cylinder(shape.size[1], radiusTop=0.0, radiusBottom=shape.size[0])
    elif shape.kind == "mesh":
        loader = {".stl": g.StlMeshGeometry, ".obj": g.ObjMeshGeometry, ".dae": g.DaeMeshGeometry}
        geom = loader[Path(shape.mesh_file).suffix.lower()].from_file(shape.mesh_file)
    else:
        raise ValueError(f"unknown shape kind {shape.kind!r}")
    return geom, material


def _matrix(position=None, quaternion=None, scale=None) -> np.ndarray:
    m = np.eye(4)
    if quaternion is not None:
        x, y, z, w = quaternion
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    if scale is not None:
        m[:3, :3] = m[:3, :3] * np.asarray(scale)[None, :]
    if position is not None:
        m[:3, 3] = position
    return m


def frame_matrix(track: Track, i: int) -> np.ndarray:
    """The 4x4 transform of `track` at frame i (a hidden node gets a vanishing scale)."""
    scale = None if track.scale is None else track.scale[i]
    if track.visible is not None and not track.visible[i]:
        scale = np.full(3, _HIDDEN)
    return _matrix(None if track.position is None else track.position[i],
                   None if track.quaternion is None else track.quaternion[i], scale)


def send_scene(vis, scene: Scene, progress: Callable[[str], None] | None = None, *,
               first_frame: bool = True) -> None:
    """Send every part, camera, background and (if `first_frame`) the first frame's node poses to a
    connected visualizer. Static pages leave the poses to the animation (a pose command that arrives after
    the animation has been paused at a time would override it)."""
    say = progress or (lambda line: None)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND[0]))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND[1]))
    # meshcat's orbit camera always looks at the origin: move the scene (and the grid) so that the camera
    # target is at the origin instead. The camera lives in three.js's y-up frame: (x, y, z) is (x, z, -y).
    shift = _matrix(position=-scene.camera_target)
    vis[ROOT].set_transform(shift)
    vis["/Grid"].set_transform(shift)
    offset = scene.camera_position - scene.camera_target
    vis["/Cameras/default/rotated/<object>"].set_property("position", [offset[0], offset[2], -offset[1]])
    root = vis[ROOT]
    step = max(len(scene.parts) // 10, 1) if len(scene.parts) >= 100 else len(scene.parts)
    for i, part in enumerate(scene.parts, start=1):
        geom, material = _meshcat_object(part)
        root[part.path].set_object(geom, material)
        root[part.path].set_transform(part.placement)
        if i % step == 0 or i == len(scene.parts):
            say(f"objects: {i}/{len(scene.parts)} sent")
    for track in scene.tracks:
        if first_frame or _is_static(track):
            root[track.path].set_transform(frame_matrix(track, 0))


def play(vis, scene: Scene, *, speed: float = 1.0, loop: bool = False,
         clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep) -> int:
    """Play the scene in real time divided by `speed` (0.25 = four times slower); frames that cannot be sent
    in time are skipped. Repeats while `loop`. Returns the number of frames sent."""
    if speed <= 0:
        raise ValueError("speed must be positive")
    times = scene.times / speed
    animated = [(vis[ROOT][t.path], t) for t in scene.tracks if not _is_static(t)]
    sent = 0
    while True:
        start = clock()
        last = -1
        while True:
            now = clock() - start
            i = int(np.searchsorted(times, now, side="right") - 1)
            if i > last:
                for node, track in animated:
                    node.set_transform(frame_matrix(track, i))
                last = i
                sent += 1
            if last >= times.size - 1:
                break
            sleep(max(min(times[last + 1] - (clock() - start), 0.05), 0.0))
        if not loop:
            return sent


def _is_static(track: Track) -> bool:
    return all(a is None or bool(np.all(a == a[:1])) for a in (track.position, track.quaternion, track.scale,
                                                              track.visible))


# ----------------------------------------------------------------------------------------------- static HTML
def scene_animation(vis, scene: Scene, speed: float = 1.0):
    """A meshcat Animation of every animated track; key times in seconds of playback (motion time / speed)."""
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    animation = Animation()
    keys = [float(t) for t in scene.times / speed]
    for track in scene.tracks:
        if _is_static(track):
            continue
        tracks = {}
        for name, jstype, values in (("position", "vector3", track.position),
                                     ("quaternion", "quaternion", track.quaternion),
                                     ("scale", "vector3", track.scale),
                                     ("visible", "boolean", track.visible)):
            if values is not None:
                vals = [bool(v) for v in values] if jstype == "boolean" else [list(map(float, v))
                                                                              for v in values]
                tracks[name] = AnimationTrack(name, jstype, list(keys), vals)
        animation.clips[vis[ROOT][track.path].path] = AnimationClip(tracks=tracks, fps=1.0)
    return animation


def _seek_script(speed: float) -> str:
    """JS that honours a ``#t=SECONDS`` URL fragment: pause the animation at that motion time."""
    return f"""<script>
(function () {{
  var match = /(?:^#|[#&])t=([-+0-9.eE]+)/.exec(window.location.hash);
  if (!match) {{ return; }}
  var t = parseFloat(match[1]) / {speed!r};
  var tries = 0;
  function seek() {{
    var a = viewer.animator;
    if ((!a || !(a.duration > 0)) && tries++ < 500) {{ setTimeout(seek, 20); return; }}
    a.pause();
    a.seek(t);
    a.display_progress(t);
    if (tries < 1000) {{ tries = 1000; setTimeout(seek, 250); }}  // once more, after late commands
  }}
  seek();
}})();
</script>
"""


def export_html(scene: Scene, out_path: str | os.PathLike, *, speed: float = 1.0, loop: bool = False,
                title: str = "iid_pin", progress: Callable[[str], None] | None = print) -> Path:
    """Write a self-contained page (meshcat's static HTML with the animation embedded) that plays offline.

    Open ``OUT.html#t=0.3`` to show the pose at 0.3 s of motion, paused. Written atomically.
    """
    from iid_pin.base.atomic import atomic_path
    if speed <= 0:
        raise ValueError("speed must be positive")
    say = progress or (lambda line: None)
    out_path = Path(out_path)
    with LocalServer() as server:
        vis = server.visualizer()
        try:
            send_scene(vis, scene, say, first_frame=False)
            animation = scene_animation(vis, scene, speed)
            say(f"animation: {scene.times.size} frames, {len(animation.clips)} animated nodes")
            vis.set_animation(animation, play=True, repetitions=math.inf if loop else 1)
            page = vis.static_html()
        finally:
            close_visualizer(vis)
    page = page.replace("<title>MeshCat</title>", f"<title>{html_lib.escape(title)}</title>", 1)
    page = page.replace("</body>", _seek_script(speed) + "</body>", 1)
    with atomic_path(out_path) as temp:
        temp.write_text(page, encoding="utf-8")
    say(f"wrote {out_path} ({len(page.encode('utf-8')) / 1e6:.1f} MB)")
    return out_path


def play_live(scene: Scene, *, speed: float = 1.0, loop: bool = False, wait_for_browser: bool = True,
              hold: bool = True, progress: Callable[[str], None] | None = print) -> int:
    """Serve the scene on 127.0.0.1, print the URL, wait for a browser, play it in real time.

    After a single play (no `loop`) the page stays live until Ctrl-C when `hold`. Returns the number of
    frames sent (until Ctrl-C stopped it).
    """
    say = progress or (lambda line: None)
    sent = 0
    with LocalServer() as server:
        say(f"meshcat viewer (local only): {server.web_url}")
        vis = server.visualizer()
        try:
            send_scene(vis, scene)
            if wait_for_browser:
                say(f"open {server.web_url} in a browser to start playback (Ctrl-C to quit)")
                vis.wait()
            duration = scene.times[-1] / speed
            say(f"playing {scene.times[-1]:.3f} s of motion at speed {speed:g} ({duration:.2f} s)"
                + (", looping" if loop else ""))
            sent = play(vis, scene, speed=speed, loop=loop)
            if hold:
                say("playback finished; the viewer stays open — press Ctrl-C to quit")
                while True:
                    time.sleep(3600)
        except KeyboardInterrupt:
            say("stopped")
        finally:
            close_visualizer(vis)
    return sent


if __name__ == "__main__" and sys.argv[1:] == ["--serve"]:
    _serve()
