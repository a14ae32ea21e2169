#!/usr/bin/env python3
"""A live web view of the cat: the 3D cat in its living room, the mode and skill, a mood plot
and the mode timeline, on a local page served by viser (docs/web_view.md).

    python -m bringup.web_view [--host 127.0.0.1] [--port 8080] [--rate 20]

Listens to /joint_states, /odom, /petcat/play_target, /petcat/mode, /petcat/active_skill and
/petcat/mood with the contract QoS and poses the project's own MuJoCo model from them
(``bringup.web_state``, which holds everything that is not ROS or viser). A bad message is
counted and skipped, never fatal. Stop with SIGINT/SIGTERM. run_all.py starts it for `--web`.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import signal
import sys
import threading
import time
from collections.abc import Callable

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.web_state import GeomShape, ModeTimeline, MoodHistory, RobotScene  # noqa: E402
from petcat_msgs_py import MOOD_LABELS, topics  # noqa: E402
from petcat_sim import scene as scene_mod  # noqa: E402

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
#: Robot pose updates per second sent to the page (the sim publishes 250 Hz; a browser
#: shows 60 at most, and 20 keeps the load of this view small on a shared machine).
DEFAULT_RATE_HZ = 20.0
#: GUI (text, plot, timeline) updates per second: the mood comes at 5 Hz.
GUI_RATE_HZ = 2.0
MOOD_WINDOW_S = 60.0
#: No robot state for this long (wall seconds): the page says so instead of a frozen cat.
STALE_AFTER_S = 2.0
#: Seconds server.stop() may take before the process exits anyway: the supervisor sends
#: SIGTERM 1.5 s after SIGINT, and viser's own stop can wait up to 6 s for its threads.
STOP_BUDGET_S = 1.0
MOOD_COLOURS = ("#e6550d", "#3182bd", "#31a354", "#756bb1", "#d6616b", "#e7ba52")


def url(host: str, port: int) -> str:
    """The address to open (a wildcard bind is reached through localhost)."""
    shown = "127.0.0.1" if host in ("0.0.0.0", "", "::") else host
    return f"http://{shown}:{port}/"


def _capsule_mesh(radius: float, half_length: float, cylinder: bool) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Vertices and faces of a MuJoCo capsule or cylinder (axis along local z, centred)."""
    import trimesh  # a viser dependency

    if cylinder:
        mesh = trimesh.creation.cylinder(radius=radius, height=2 * half_length, sections=20)
    else:
        mesh = trimesh.creation.capsule(height=2 * half_length, radius=radius, count=[12, 12])
    return np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32)


class WebPage:
    """The viser page: the scene and the GUI are built once, then updated in place.

    Every method is called from one thread (the node's loop); viser sends the changes to
    every open browser from its own thread."""

    def __init__(self, server: object, scene: RobotScene) -> None:
        import viser.uplot

        self.server = server
        self.scene = scene
        server.gui.configure_theme(control_width="medium")
        # South of the cat's start, looking north: the cat, the ball, the couch and the bed.
        server.initial_camera.position = (0.0, -3.2, 2.2)
        server.initial_camera.look_at = (0.0, 0.6, 0.0)
        api = server.scene
        api.set_up_direction("+z")
        # Plain lights instead of viser's default image-based lighting and shadows: the page
        # draws its first frame in a few seconds, not a minute, in a browser without a GPU
        # (software WebGL), and keeps a laptop's CPU free; the room needs no reflections.
        api.configure_environment_map(None)
        api.configure_default_lights(enabled=True, cast_shadow=False)
        api.add_light_ambient("/lights/room", color=(255, 250, 240), intensity=1.2)
        floor = scene_mod.ROOM_HALF * 2
        api.add_box("/room/floor", color=(158, 122, 87), dimensions=(floor, floor, 0.01),
                    position=(0.0, 0.0, -0.005))
        api.add_grid("/room/grid", width=floor, height=floor, cell_size=0.5,
                     section_size=1.0, position=(0.0, 0.0, 0.001))
        for shape in scene.static:
            if shape.kind != "plane":  # the infinite floor plane: the floor box above
                self._add_shape("/room", shape)
        self.handles = [self._add_shape("/cat", shape) for shape in scene.moving]
        self.update_pose()

        gui = server.gui
        gui.add_markdown("### petcat live")
        self.mode = gui.add_text("Mode", "(waiting)", disabled=True)
        self.skill = gui.add_text("Skill", "(waiting)", disabled=True)
        self.status = gui.add_markdown("*waiting for robot state*")
        series = [viser.uplot.Series(label="s ago")]
        series += [viser.uplot.Series(label=label, stroke=colour, width=2)
                   for label, colour in zip(MOOD_LABELS, MOOD_COLOURS, strict=True)]
        empty = MoodHistory().series(0.0)
        self.mood = gui.add_uplot(
            data=empty, series=tuple(series), title=f"Mood (last {MOOD_WINDOW_S:.0f} s)",
            scales={"x": viser.uplot.Scale(time=False, range=(-MOOD_WINDOW_S, 0.0)),
                    "y": viser.uplot.Scale(range=(-1.0, 1.0))},
            aspect=1.6)
        gui.add_markdown("**Mode timeline** (newest first)")
        self.timeline = gui.add_markdown("*no /petcat/mode heard yet*")

    def _add_shape(self, root: str, shape: GeomShape) -> object:
        api = self.server.scene
        name = f"{root}/{shape.name}"
        colour = shape.rgb255
        opacity = shape.rgba[3] if shape.rgba[3] < 1.0 else None
        size = shape.size
        pos, wxyz = self.scene.world_poses((shape,))
        pose = {"position": tuple(pos[0]), "wxyz": tuple(wxyz[0])}
        if shape.kind == "box":
            return api.add_box(name, color=colour, dimensions=tuple(2 * s for s in size),
                               opacity=opacity, **pose)
        if shape.kind == "sphere":
            return api.add_icosphere(name, radius=size[0], color=colour, subdivisions=2,
                                     opacity=opacity, **pose)
        if shape.kind == "ellipsoid":
            return api.add_icosphere(name, radius=1.0, color=colour, subdivisions=2,
                                     scale=size, opacity=opacity, **pose)
        vertices, faces = _capsule_mesh(size[0], size[1], cylinder=shape.kind == "cylinder")
        return api.add_mesh_simple(name, vertices, faces, color=colour, opacity=opacity,
                                   **pose)

    def update_pose(self) -> None:
        """Move the moving geoms to the scene's current pose (one atomic page update)."""
        positions, quats = self.scene.world_poses()
        with self.server.atomic():
            for handle, p, q in zip(self.handles, positions, quats, strict=True):
                handle.position = p
                handle.wxyz = q

    def update_gui(self, mode: str | None, skill: str | None, status: str,
                   mood: MoodHistory, timeline: ModeTimeline, now: float) -> None:
        self.mode.value = mode or "(waiting)"
        self.skill.value = skill or "(waiting)"
        self.status.content = status
        self.mood.data = mood.series(now)
        self.timeline.content = timeline.markdown(now)


class WebViewState:
    """Everything the node hears, kept as plain values (the ROS callbacks only store)."""

    def __init__(self, log: Callable[[str], None] = print) -> None:
        self.log = log
        self.joints_raw: bytes | None = None
        self.odom_raw: bytes | None = None
        self.ball: np.ndarray | None = None
        self.skill: str | None = None
        self.mood = MoodHistory(MOOD_WINDOW_S)
        self.timeline = ModeTimeline()
        self.rejected: dict[str, int] = {}
        self.last_state: float | None = None  # wall time of the newest pose shown
        self.last_error: str = ""

    def reject(self, topic: str, exc: Exception) -> None:
        """Count a message that could not be used; say why the first time per topic (the
        contract's errors name the fix), then only count (a bad sender repeats itself)."""
        n = self.rejected[topic] = self.rejected.get(topic, 0) + 1
        self.last_error = f"{topic}: {exc}"
        if n == 1:
            self.log(f"[web] rejected a message on {topic} (counted on the page from now "
                     f"on): {exc}")

    def status(self, now: float) -> str:
        if self.last_state is None:
            text = "*waiting for robot state (/joint_states + /odom)*"
        elif now - self.last_state > STALE_AFTER_S:
            text = f"**no robot state for {now - self.last_state:.0f} s**"
        else:
            text = "robot state: live"
        if self.rejected:
            counts = ", ".join(f"{t} {n}" for t, n in sorted(self.rejected.items()))
            text += f"  \nrejected messages: {counts}"
        return text


def _guarded(state: WebViewState, topic: str, handler: Callable[[object], None]
             ) -> Callable[[object], None]:
    """A callback that counts whatever its handler raises instead of crashing the view."""
    def callback(msg: object) -> None:
        try:
            handler(msg)
        except Exception as exc:  # a live view must outlive any bad message
            state.reject(topic, exc)
    return callback


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to bind (default {DEFAULT_HOST}: this machine only; "
                   "0.0.0.0 opens it to the network)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"default {DEFAULT_PORT}")
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ,
                   help=f"pose updates per second (default {DEFAULT_RATE_HZ:g})")
    args = p.parse_args(argv)
    if not 1.0 <= args.rate <= 60.0:
        p.error("--rate must be in [1, 60]")

    import rclpy
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile
    from rclpy.serialization import deserialize_message
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float32MultiArray, String

    from petcat_msgs_py.ros import codec, qos

    try:
        import viser
    except ImportError:
        print("[web] viser is not installed: pip install -e '.[web]'", flush=True)
        return 2

    # A view must never slow a realtime sim: it runs at low CPU priority, like the camera.
    os.nice(10)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())

    state = WebViewState(log=lambda text: print(text, flush=True))
    scene = RobotScene()
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    if server.get_port() != args.port:  # viser moves on to the next free port
        print(f"[web] port {args.port} is busy; serving on {server.get_port()} instead",
              flush=True)
    page = WebPage(server, scene)
    print(f"[web] live view at {url(args.host, server.get_port())}", flush=True)

    def on_mode(msg: String) -> None:
        state.timeline.on_mode(time.monotonic(), codec.decode_mode(msg).value)

    def on_skill(msg: String) -> None:
        state.skill = codec.decode_active_skill(msg)

    def on_mood(msg: Float32MultiArray) -> None:
        state.mood.add(time.monotonic(), codec.decode_mood(msg).values)

    def on_ball(msg: PointStamped) -> None:
        state.ball = codec.decode_point(msg, "play target")[1]

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("petcat_web_view")
    # The contract's sensor QoS with a history of one: a view wants the newest sample only,
    # and a low-priority process that falls behind a 250 Hz stream must not work through a
    # backlog of stale poses (or make a mode change wait behind them). Best effort and
    # volatile as the contract says, so it matches the robot's publishers.
    newest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=qos.SENSOR.reliability, durability=qos.SENSOR.durability)
    # The robot state arrives raw: storing bytes is cheap, and only the newest sample is
    # decoded, once per frame.
    node.create_subscription(JointState, topics.JOINT_STATES,
                             lambda data: setattr(state, "joints_raw", data), newest, raw=True)
    node.create_subscription(Odometry, topics.ODOM,
                             lambda data: setattr(state, "odom_raw", data), newest, raw=True)
    for msg_type, topic, handler, profile in (
            (String, topics.MODE, on_mode, qos.for_topic(topics.MODE)),
            (String, topics.ACTIVE_SKILL, on_skill, qos.for_topic(topics.ACTIVE_SKILL)),
            (Float32MultiArray, topics.MOOD, on_mood, qos.for_topic(topics.MOOD)),
            (PointStamped, topics.PLAY_TARGET, on_ball, newest)):
        node.create_subscription(msg_type, topic, _guarded(state, topic, handler), profile)
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def pose_from_state() -> bool:
        """Pose the scene from the newest state; False if there is none or it is bad."""
        joints_raw, odom_raw = state.joints_raw, state.odom_raw
        if joints_raw is None or odom_raw is None:
            return False
        state.joints_raw = state.odom_raw = None
        try:
            joints = codec.decode_joint_state(deserialize_message(joints_raw, JointState))[1]
        except Exception as exc:  # bad bytes or a contract violation
            state.reject(topics.JOINT_STATES, exc)
            return False
        try:
            base = codec.decode_odometry(deserialize_message(odom_raw, Odometry))[1]
        except Exception as exc:  # the same
            state.reject(topics.ODOM, exc)
            return False
        scene.pose(joints.position, base.position, base.orientation, state.ball)
        return True

    period, gui_period = 1.0 / args.rate, 1.0 / GUI_RATE_HZ
    next_frame = next_gui = time.monotonic()
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=max(0.0, min(next_frame - time.monotonic(), 0.05)))
            now = time.monotonic()
            if now < next_frame:
                continue
            next_frame = max(next_frame + period, now)  # no burst after a stall
            try:
                if pose_from_state():
                    state.last_state = now
                    page.update_pose()
                if now >= next_gui:
                    next_gui = now + gui_period
                    page.update_gui(state.timeline.current, state.skill, state.status(now),
                                    state.mood, state.timeline, now)
            except Exception as exc:  # keep serving; say what went wrong
                state.reject("page", exc)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.shutdown()
        # viser's stop joins its threads for up to 6 s; the supervisor escalates after
        # 1.5 s. Its threads are daemons, so give it a bounded moment and then exit.
        stopper = threading.Thread(target=server.stop, daemon=True)
        stopper.start()
        stopper.join(STOP_BUDGET_S)
    rejected = sum(state.rejected.values())
    print(f"[web] stopped ({state.timeline.changes} mode changes seen, {rejected} messages "
          f"rejected{': ' + state.last_error if rejected else ''})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
