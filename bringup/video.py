#!/usr/bin/env python3
"""Film a run from the robot's published state: an MP4 whose length is the simulated time.

    python -m bringup.video --output run.mp4 [--fps 20] [--camera follow] [--size 640x480]

Listens to /joint_states, /odom and /petcat/play_target, poses the project's model
kinematically at each frame time (sim time, from the state stamps) and renders offscreen
(EGL/OSMesa, shadows off). Rendering runs at low CPU priority and catches up after the
run if it falls behind, so it never slows a realtime sim. Stop with SIGINT/SIGTERM.
run_all.py starts it for `--video PATH`.
"""

from __future__ import annotations

import argparse
import collections
import os
import pathlib
import signal
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]

from petcat_msgs_py import errors, topics  # noqa: E402
from petcat_msgs_py.ros import codec, qos  # noqa: E402

Pose = tuple  # (joints, base position, base orientation, ball or None)


class FrameClock:
    """Turns state stamps into frame times: one pose per 1/fps of sim time, gaps filled."""

    def __init__(self, fps: int) -> None:
        self.period = 1.0 / fps
        self.next_time: float | None = None
        self.last_stamp: float | None = None

    def frames_due(self, stamp: float) -> int:
        if self.last_stamp is not None and stamp < self.last_stamp - 1e-9:
            self.next_time = None  # clock went backwards: a sim reset, start over
        self.last_stamp = stamp
        if self.next_time is None:
            self.next_time = stamp + self.period
            return 1
        n = 0
        while stamp + 1e-9 >= self.next_time:
            self.next_time += self.period
            n += 1
        return n


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r} is not WIDTHxHEIGHT") from None
    return w, h


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--output", type=pathlib.Path, required=True)
    p.add_argument("--fps", type=int, default=20)
    p.add_argument("--camera", default="overview", choices=("overview", "follow"))
    p.add_argument("--size", type=parse_size, default=(640, 480))
    args = p.parse_args(argv)

    import rclpy
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from petcat_sim.render import FrameGrabber
    from petcat_sim.video import KinematicReplay, Mp4Writer

    os.nice(10)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))

    replay = KinematicReplay()
    width, height = args.size
    grabber = FrameGrabber(replay.model, width, height, camera=args.camera)
    writer = Mp4Writer(args.output, width, height, args.fps)
    clock = FrameClock(args.fps)
    pending: collections.deque[Pose] = collections.deque()
    latest = {"odom": None, "ball": None}

    def on_odom(msg: Odometry) -> None:
        try:
            latest["odom"] = codec.decode_odometry(msg)[1]
        except errors.ContractError:
            pass

    def on_ball(msg: PointStamped) -> None:
        try:
            latest["ball"] = codec.decode_point(msg, "play target")[1]
        except errors.ContractError:
            pass

    def on_joints(msg: JointState) -> None:
        base = latest["odom"]
        if base is None:
            return
        try:
            stamp, joints = codec.decode_joint_state(msg)
        except errors.ContractError:
            return
        pose = (joints.position, base.position, base.orientation, latest["ball"])
        pending.extend([pose] * clock.frames_due(stamp))

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("petcat_video")
    node.create_subscription(JointState, topics.JOINT_STATES, on_joints, qos.SENSOR)
    node.create_subscription(Odometry, topics.ODOM, on_odom, qos.SENSOR)
    node.create_subscription(PointStamped, topics.PLAY_TARGET, on_ball, qos.SENSOR)
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def render_one() -> None:
        joints, position, orientation, ball = pending.popleft()
        writer.write(grabber(replay.pose(joints, position, orientation, ball)))

    try:
        while not stop["now"]:
            executor.spin_once(timeout_sec=0.0 if pending else 0.05)
            if pending:
                render_one()
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.shutdown()
        if pending:
            print(f"[video] rendering {len(pending)} remaining frames ...", flush=True)
        while pending:
            render_one()
        writer.close()
        grabber.close()
    print(f"[video] wrote {writer.frames} frames ({writer.duration:.1f} s at {args.fps} fps) "
          f"to {args.output}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
