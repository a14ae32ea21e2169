"""The live web view (bringup/web_view.py, bringup/web_state.py, docs/web_view.md).

Fast tests check the plain-Python part without a browser or ROS: the cat's geoms posed by
MuJoCo's forward kinematics, the mood window, the mode timeline, bad-message handling, the
viser page on a real server, run_all's --web flags. The graph test starts
``run_all.py --web`` and loads the page in headless Chromium (the Debian package, driven over
the DevTools protocol with the ``websockets`` client viser already needs): it waits for a real
mode name, the mood plot and live robot state on the page, takes a screenshot and checks it
is not blank, then stops run_all with SIGINT and checks nothing is left behind.

Set PETCAT_WEB_SCREENSHOT=path.png to keep a small copy of the screenshot (docs/web_view.png
is made that way).
"""

from __future__ import annotations

import base64
import io
import json
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

import mujoco
import numpy as np
import pytest
from helpers import alive, descendants

from bringup.child import stop_processes
from bringup.web_state import ModeTimeline, MoodHistory, RobotScene
from petcat_msgs_py import MOOD_LABELS, robot
from petcat_msgs_py.types import Mode
from petcat_sim import go1_model
from petcat_sim import scene as scene_mod

REPO = pathlib.Path(__file__).resolve().parents[1]
RUN_ALL = [sys.executable, str(REPO / "bringup" / "run_all.py")]
#: Seconds run_all gets after SIGINT (it stops its nodes first), then SIGTERM, SIGKILL.
RUN_ALL_GRACE = (15.0, 5.0, 3.0)
MODES = {m.value for m in Mode}
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: The page's size in the browser: small, since SwiftShader draws every frame on the CPU.
WIDTH, HEIGHT = 1024, 640


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _random_pose(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    joints = rng.uniform(robot.JOINT_LOWER, robot.JOINT_UPPER)
    quat = rng.normal(size=4)
    return joints, np.array([0.4, -0.3, 0.31]), quat / np.linalg.norm(quat)


# --------------------------------------------------------------------------- plain Python


def test_scene_geoms_are_mujocos_forward_kinematics() -> None:
    scene = RobotScene()
    joints, base, quat = _random_pose(3)
    ball = np.array([1.0, 0.5, scene_mod.BALL_RADIUS])
    scene.pose(joints, base, quat, ball)
    positions, quats = scene.world_poses()

    # The reference: a fresh model, qpos set joint by joint by name, the full mj_forward.
    m = scene_mod.load_model()
    d = mujoco.MjData(m)
    for name, q in zip(robot.JOINT_NAMES, joints, strict=True):
        d.joint(name).qpos[0] = q
    d.joint("base").qpos[:] = [*base, *quat]
    d.joint("ball").qpos[:3] = ball
    mujoco.mj_forward(m, d)
    rot = np.zeros(9)
    for shape, p, q in zip(scene.moving, positions, quats, strict=True):
        np.testing.assert_allclose(p, d.geom_xpos[shape.index], atol=1e-9, err_msg=shape.name)
        mujoco.mju_quat2Mat(rot, q)
        np.testing.assert_allclose(rot, d.geom_xmat[shape.index], atol=1e-9,
                                   err_msg=shape.name)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-9

    # And it is the cat: every foot is one calf length below its calf joint, the coat box
    # sits on the base with the base's orientation, the ball is where /play_target said.
    by_name = {s.name.rsplit("_", 1)[0]: (s, p, q)
               for s, p, q in zip(scene.moving, positions, quats, strict=True)}
    for leg in robot.LEG_NAMES:
        foot = by_name[leg][1]
        calf = d.xpos[m.body(f"{leg}_calf").id]
        assert np.linalg.norm(foot - calf) == pytest.approx(go1_model.LINK_LENGTH, abs=1e-9)
    coat = next((s, p, q) for s, p, q in zip(scene.moving, positions, quats, strict=True)
                if s.kind == "box" and s.size == pytest.approx((0.19, 0.075, 0.056)))
    np.testing.assert_allclose(coat[1], base, atol=1e-9)
    assert abs(float(np.dot(coat[2], quat))) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(by_name["ball"][1], ball, atol=1e-12)


def test_scene_draws_the_room_once_and_moves_the_cat() -> None:
    scene = RobotScene()
    static = {s.name.rsplit("_", 1)[0] for s in scene.static}
    moving = {s.name.rsplit("_", 1)[0] for s in scene.moving}
    assert {"couch", "cat_bed", "wall_north", "floor"} <= static
    assert {"ball", *robot.LEG_NAMES} <= moving and not static & moving
    # the collision-only trunk cylinders (group 3) are hidden, as in MuJoCo's viewer
    assert not {"trunk_left", "trunk_right"} & moving
    joints, base, quat = _random_pose(5)
    scene.pose(joints, base, quat)
    before = scene.world_poses(scene.static)[0]
    cat = [i for i, s in enumerate(scene.moving) if not s.name.startswith("ball")]
    first = scene.world_poses()[0][cat]
    scene.pose(joints, base + [1.0, -0.5, 0.0], quat)
    np.testing.assert_allclose(scene.world_poses()[0][cat], first + [1.0, -0.5, 0.0],
                               atol=1e-9)
    np.testing.assert_allclose(scene.world_poses(scene.static)[0], before)


def test_mood_history_keeps_the_last_window() -> None:
    mood = MoodHistory(window=60.0)
    assert [len(a) for a in mood.series(0.0)] == [0] * (1 + len(MOOD_LABELS))
    for i in range(100):
        mood.add(float(i), np.full(len(MOOD_LABELS), i / 100))
    t, *dims = mood.series(99.0)
    assert len(dims) == len(MOOD_LABELS) and len(t) == 61  # 39 .. 99 s
    assert t[0] == pytest.approx(-60.0) and t[-1] == 0.0 and np.all(np.diff(t) > 0)
    assert dims[0][-1] == pytest.approx(0.99)
    assert len(mood.series(200.0)[0]) == 0  # nothing heard for a minute: an empty plot
    mood.add(5.0, np.zeros(len(MOOD_LABELS)))  # a clock that went back starts over
    assert len(mood) == 1
    with pytest.raises(ValueError):
        mood.add(6.0, np.zeros(3))


def test_mode_timeline_bookkeeping() -> None:
    timeline = ModeTimeline(keep=3)
    assert timeline.current is None and "no /petcat/mode" in timeline.markdown(0.0)
    timeline.on_mode(10.0, "RESTING")
    timeline.on_mode(12.0, "RESTING")  # a latched re-send is no change
    timeline.on_mode(14.5, "OBSERVING")
    timeline.on_mode(20.0, "PLAYING")
    assert timeline.current == "PLAYING" and timeline.changes == 3
    assert [(s.mode, s.duration(25.0)) for s in timeline.spans] == [
        ("RESTING", 4.5), ("OBSERVING", 5.5), ("PLAYING", 5.0)]
    lines = timeline.markdown(25.0).splitlines()
    assert lines[2] == "| PLAYING (now) | 5.0 s |" and lines[-1] == "| RESTING | 4.5 s |"
    timeline.on_mode(30.0, "GROOMING")
    assert [s.mode for s in timeline.spans] == ["OBSERVING", "PLAYING", "GROOMING"]


def test_bad_messages_are_counted_not_raised() -> None:
    from bringup.web_view import STALE_AFTER_S, WebViewState, _guarded

    said: list[str] = []
    state = WebViewState(log=said.append)
    assert "waiting" in state.status(0.0)

    def boom(msg: object) -> None:
        raise ValueError(f"bad {msg}")

    callback = _guarded(state, "/petcat/mood", boom)
    callback("one")
    callback("two")
    assert state.rejected == {"/petcat/mood": 2} and "bad two" in state.last_error
    assert len(said) == 1 and "/petcat/mood" in said[0] and "bad one" in said[0]
    state.last_state = 10.0
    assert "live" in state.status(10.5) and "/petcat/mood 2" in state.status(10.5)
    assert "no robot state for" in state.status(10.0 + STALE_AFTER_S + 1)


def test_page_builds_on_a_viser_server_and_moves_the_cat() -> None:
    viser = pytest.importorskip("viser")
    from bringup.web_view import WebPage

    scene = RobotScene()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        page = WebPage(server, scene)
        assert len(page.handles) == len(scene.moving)
        joints, base, quat = _random_pose(7)
        scene.pose(joints, base, quat)
        page.update_pose()
        positions, quats = scene.world_poses()
        for handle, p, q in zip(page.handles, positions, quats, strict=True):
            np.testing.assert_allclose(handle.position, p)
            np.testing.assert_allclose(handle.wxyz, q)
        mood, timeline = MoodHistory(), ModeTimeline()
        mood.add(1.0, np.linspace(-1, 1, len(MOOD_LABELS)))
        timeline.on_mode(0.0, "RESTING")
        page.update_gui("RESTING", "stay", "robot state: live", mood, timeline, 2.0)
        assert page.mode.value == "RESTING" and page.skill.value == "stay"
        assert len(page.mood.data) == 1 + len(MOOD_LABELS) and len(page.mood.data[0]) == 1
        assert "RESTING (now)" in page.timeline.content
    finally:
        server.stop()


def test_run_all_web_flags(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("viser")
    from bringup import run_all

    port = free_port()
    args = run_all.parse_args(["--web", "--web-port", str(port)])
    assert run_all.web_url(args) == f"http://127.0.0.1:{port}/"
    (spec,) = run_all.web_specs(args)
    assert spec.argv[1:] == ["-m", "bringup.web_view", "--host", "127.0.0.1",
                             "--port", str(port)] and spec.respawn
    # The sim holds its clock until the web view has subscribed too (one listener more).
    def listeners(a: object) -> int:
        sim = next(s for s in run_all.node_specs(a) if s.name == "sim")
        return int(next(v for v in sim.argv if v.startswith("wait_for_subscribers:="))
                   .split(":=")[1])

    assert listeners(args) == listeners(run_all.parse_args([])) + 1
    assert run_all.web_specs(run_all.parse_args([])) == []
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        with pytest.raises(SystemExit):
            run_all.parse_args(["--web", "--web-port", str(busy.getsockname()[1])])
    assert "pick another port" in capsys.readouterr().err


# --------------------------------------------------------------------------- the graph


@pytest.mark.ros
@pytest.mark.slow
def test_the_view_outlives_bad_messages_and_stops_on_sigint(ros_context) -> None:
    """Garbage on every topic it reads: each is rejected and named once, the view keeps
    serving, takes a good mode after them and exits 0 on SIGINT."""
    pytest.importorskip("viser")
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float32MultiArray, String

    from bringup.child import ChildProcess
    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import qos

    port = free_port()
    view = ChildProcess([sys.executable, "-m", "bringup.web_view", "--port", str(port)],
                        name="web_view", env={"PYTHONUNBUFFERED": "1"})
    node = rclpy.create_node("test_web_view_fuzz", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    pubs = {name: node.create_publisher(cls, name, qos.for_topic(name)) for name, cls in (
        (topics.MODE, String), (topics.ACTIVE_SKILL, String), (topics.MOOD, Float32MultiArray),
        (topics.JOINT_STATES, JointState), (topics.ODOM, Odometry))}
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = topics.ODOM_FRAME, topics.BASE_FRAME
    odom.pose.pose.orientation.w = 1.0
    bad_joints = JointState(name=["tail_joint"], position=[float("nan")])
    mood = Float32MultiArray(data=[0.5, float("nan")])  # no layout, NaN
    try:
        deadline = time.monotonic() + 120
        while not all(p.get_subscription_count() for p in pubs.values()) \
                or not http_answers(f"http://127.0.0.1:{port}/"):
            assert view.running, view.output()
            assert time.monotonic() < deadline, f"the view did not come up:\n{view.output()}"
            executor.spin_once(timeout_sec=0.2)
        deadline = time.monotonic() + 60
        expected = [topics.MODE, topics.ACTIVE_SKILL, topics.MOOD, topics.JOINT_STATES]
        while any(f"rejected a message on {t} " not in view.output() for t in expected):
            assert view.running, view.output()
            assert time.monotonic() < deadline, f"not all rejected:\n{view.output()}"
            pubs[topics.MODE].publish(String(data="NOT_A_MODE"))
            pubs[topics.ACTIVE_SKILL].publish(String(data="fly"))
            pubs[topics.MOOD].publish(mood)
            pubs[topics.JOINT_STATES].publish(bad_joints)
            pubs[topics.ODOM].publish(odom)
            executor.spin_once(timeout_sec=0.5)
        pubs[topics.MODE].publish(String(data="RESTING"))
        executor.spin_once(timeout_sec=2.0)
        assert view.running and http_answers(f"http://127.0.0.1:{port}/"), view.output()
        view.signal(signal.SIGINT)
        view.proc.wait(timeout=30)
    finally:
        text = view.output()
        code = view.stop()
        executor.shutdown()
        node.destroy_node()
    assert code == 0, text
    assert "[web] stopped (" in text and "messages rejected" in text, text
    assert "unknown mode 'NOT_A_MODE'" in text, text


# --------------------------------------------------------------------------- the graph


def http_answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=5) as reply:
            return reply.status == 200
    except (OSError, urllib.error.URLError):
        return False


class HeadlessChromium:
    """Debian's chromium, headless, WebGL on SwiftShader, driven over the DevTools protocol
    (one page target, synchronous calls with bounded waits)."""

    FLAGS = ("--headless=new", "--no-sandbox", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--no-first-run",
             "--no-default-browser-check", "--disable-extensions", "--mute-audio",
             "--remote-debugging-port=0", "--remote-allow-origins=*",
             "--window-size=1024,640")

    def __init__(self, profile: pathlib.Path, timeout: float = 90.0) -> None:
        from websockets.sync.client import connect

        self.log = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen([CHROMIUM, *self.FLAGS, f"--user-data-dir={profile}",
                                      "about:blank"], stdout=self.log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        self.ws = None
        self._id = 0
        active = profile / "DevToolsActivePort"
        deadline = time.monotonic() + timeout
        page = None
        while page is None:
            assert self.proc.poll() is None, f"chromium exited:\n{self.output()}"
            assert time.monotonic() < deadline, f"no DevTools page in {timeout} s:\n" + \
                self.output()
            time.sleep(0.5)
            try:
                port = int(active.read_text().split()[0])
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list",
                                            timeout=5) as reply:
                    targets = json.load(reply)
            except (OSError, ValueError, IndexError):
                continue
            page = next((t for t in targets if t.get("type") == "page"), None)
        self.ws = connect(page["webSocketDebuggerUrl"], max_size=64 * 2**20,
                          open_timeout=30)

    def output(self) -> str:
        self.log.flush()
        self.log.seek(0)
        return self.log.read()[-4000:]

    def call(self, method: str, params: dict | None = None, timeout: float = 60.0) -> dict:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params or {}}))
        deadline = time.monotonic() + timeout
        while True:  # events come in between: skip them
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"DevTools {method}: no answer in {timeout} s")
            reply = json.loads(self.ws.recv(timeout=left))
            if reply.get("id") == self._id:
                assert "error" not in reply, f"DevTools {method}: {reply['error']}"
                return reply["result"]

    def evaluate(self, expression: str, timeout: float = 30.0) -> object:
        """The value of ``expression`` in the page; None if the page is too busy to answer
        within ``timeout`` (a software-rendered page on a loaded machine can be)."""
        try:
            result = self.call("Runtime.evaluate", {"expression": expression,
                                                    "returnByValue": True}, timeout)
        except TimeoutError:
            return None
        return result["result"].get("value")

    def screenshot(self, timeout: float = 60.0) -> np.ndarray:
        from PIL import Image

        reply = self.call("Page.captureScreenshot", {"format": "png"}, timeout)
        data = base64.b64decode(reply["data"])
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))

    def close(self) -> None:
        if self.ws is not None:
            self.ws.close()
        stop_processes([self.proc], (5.0, 3.0, 3.0), whole_group=True)
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # its helpers, if any outlived it
        except (ProcessLookupError, PermissionError):
            pass
        self.log.close()


#: What the page shows, read in the browser: the GUI's text fields (mode, skill), the
#: visible text, and how many canvases (the 3D view, the plot) and uPlot charts it has.
PAGE_PROBE = """(() => ({
  inputs: Array.from(document.querySelectorAll('input')).map(i => i.value),
  text: document.body ? document.body.innerText : '',
  canvases: document.querySelectorAll('canvas').length,
  uplots: document.querySelectorAll('.uplot').length,
}))()"""


def _page_ready(page: dict | None) -> bool:
    return bool(page) and bool(MODES & set(page["inputs"])) and page["uplots"] >= 1 \
        and page["canvases"] >= 2 and "robot state: live" in page["text"] \
        and "Mood (last 60 s)" in page["text"] and "(now)" in page["text"]


def _blank(image: np.ndarray) -> str | None:
    """Why a screenshot does not show the rendered room (None: it does). The page is white
    until Three.js draws; the room is mostly the wooden floor, brown in any light."""
    if float(image.std()) < 20.0:
        return f"nearly uniform (std {image.std():.1f})"
    colours = len(np.unique((image // 8).reshape(-1, 3), axis=0))
    if colours < 100:
        return f"only {colours} distinct colours"
    view = image[:, : image.shape[1] * 2 // 3].astype(int)  # the GUI panel is on the right
    drawn = (view.min(axis=2) < 230).mean()
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    brown = ((r > g) & (g > b) & (r - b > 30)).mean()
    if drawn < 0.25 or brown < 0.1:
        return f"3D view {drawn:.0%} drawn, {brown:.0%} floor-coloured"
    return None


def _keep_screenshot(image: np.ndarray, path: str) -> None:
    """A small copy for the docs: a 256-colour palette."""
    from PIL import Image

    Image.fromarray(image).quantize(colors=256, method=Image.Quantize.FASTOCTREE,
                   dither=Image.Dither.NONE).save(path, optimize=True)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(900)
def test_run_all_web_serves_a_live_page(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("rclpy")
    pytest.importorskip("viser")
    if CHROMIUM is None:
        pytest.skip("no chromium on PATH: apt-get install -y chromium (the page is checked in "
                    "a real browser)")
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    log = tempfile.TemporaryFile(mode="w+")
    # --duration is simulated time and only a safety net: the test stops the run itself.
    proc = subprocess.Popen([*RUN_ALL, "--web", "--web-port", str(port), "--duration", "900",
                             "--quiet"], cwd=REPO, stdout=log, stderr=subprocess.STDOUT)

    def output() -> str:
        log.flush()
        log.seek(0)
        return log.read()

    browser = None
    seen: set[int] = set()
    page = None
    started = time.monotonic()
    phases: dict[str, float] = {}  # seconds from the start, for a failure report
    try:
        deadline = time.monotonic() + 180
        while not http_answers(url):
            assert proc.poll() is None, f"run_all exited:\n{output()}"
            assert time.monotonic() < deadline, f"{url} did not answer in 180 s:\n{output()}"
            time.sleep(1.0)
        phases["http"] = time.monotonic() - started
        seen |= descendants(proc.pid)
        browser = HeadlessChromium(tmp_path / "chromium-profile")
        phases["browser"] = time.monotonic() - started
        # The page's own size, whatever the headless window's decorations take.
        browser.call("Emulation.setDeviceMetricsOverride", {
            "width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False})
        browser.call("Page.navigate", {"url": url}, timeout=180)
        # The brain latches a mode at start-up; the sim publishes once every listener
        # (the web view included) has subscribed. On a loaded machine both take a while.
        deadline = time.monotonic() + 300
        while not _page_ready(page):
            assert proc.poll() is None, f"run_all exited:\n{output()}"
            assert time.monotonic() < deadline, (
                f"the page never showed a mode, the mood plot and live state in 300 s "
                f"{phases}: {page}\n{output()}")
            time.sleep(1.0)
            page = browser.evaluate(PAGE_PROBE)
            seen |= descendants(proc.pid)
        phases["page"] = time.monotonic() - started
        # SwiftShader on a loaded machine can take tens of seconds to draw the first frame
        # (and seconds per screenshot): shoot until the 3D view shows the room.
        deadline = time.monotonic() + 300
        while True:
            try:
                image = browser.screenshot(timeout=120)
            except TimeoutError:
                image = None
            problem = "no screenshot" if image is None else _blank(image)
            if problem is None:
                break
            assert time.monotonic() < deadline, f"after 300 s {phases}: {problem}"
            time.sleep(2.0)
        phases["rendered"] = time.monotonic() - started
    finally:
        if browser is not None:
            browser.close()
        seen |= descendants(proc.pid)
        stop_processes([proc], RUN_ALL_GRACE)
    phases["stopped"] = time.monotonic() - started
    text = output()
    log.close()
    print(f"phases (s from start): {phases}")

    if os.environ.get("PETCAT_WEB_SCREENSHOT"):
        _keep_screenshot(image, os.environ["PETCAT_WEB_SCREENSHOT"])
    assert image.shape == (HEIGHT, WIDTH, 3), image.shape
    assert f"[run_all] web view: {url}" in text, text
    assert f"[web] live view at {url}" in text, text
    assert "[web] stopped" in text, f"the web view did not stop cleanly on SIGINT:\n{text}"
    assert proc.returncode == 0, text
    assert not alive(seen), f"left behind: {alive(seen)}"
    assert not http_answers(url), "the web view still serves after run_all stopped"
