"""The README's picture and GIF of the cat, rendered by the project from a recorded life.

Runs the whole graph (lockstep) with ``--record``, picks the liveliest stretch of the
recording (the most trunk travel in a window), films it with the ``follow`` camera through
the same kinematic replay ``--video`` uses, and writes a GIF and a still PNG.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys
import tempfile
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py import topics

REPO = pathlib.Path(__file__).resolve().parents[1]


@dataclass
class MediaArgs:
    out_dir: str = "docs/media"
    """where petcat.gif and petcat.png go (relative to the repository)"""
    seed: int = 3
    """seed of the recorded life"""
    minutes: float = 2.0
    """simulated minutes to record (the clip is the liveliest stretch of them)"""
    clip_seconds: float = 6.0
    """length of the GIF in simulated seconds"""
    fps: int = 8
    width: int = 400
    height: int = 270


def _ns(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_poses(mcap: pathlib.Path) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray | None]]:
    """(stamp, joints, base position, base orientation wxyz, ball) per /joint_states."""
    from mcap_ros2.reader import read_ros2_messages

    odom, ball, poses = None, None, []
    for m in read_ros2_messages(str(mcap), topics=[topics.JOINT_STATES, topics.ODOM,
                                                   topics.PLAY_TARGET]):
        msg = m.ros_msg
        if m.channel.topic == topics.ODOM:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            odom = (np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z]))
        elif m.channel.topic == topics.PLAY_TARGET:
            ball = np.array([msg.point.x, msg.point.y, msg.point.z])
        elif odom is not None and len(msg.position) == 12:
            poses.append((_ns(msg.header.stamp), np.array(msg.position), *odom, ball))
    poses.sort(key=lambda p: p[0])
    return poses


def liveliest_window(stamps: np.ndarray, positions: np.ndarray, seconds: float) -> float:
    """Start time of the ``seconds`` window with the most trunk travel."""
    steps = np.r_[0.0, np.linalg.norm(np.diff(positions[:, :2], axis=0), axis=1)]
    travel = np.cumsum(steps)
    best, best_start = -1.0, float(stamps[0])
    for i, start in enumerate(stamps):
        j = np.searchsorted(stamps, start + seconds)
        if j >= len(stamps):
            break
        if travel[j] - travel[i] > best:
            best, best_start = travel[j] - travel[i], float(start)
    return best_start


def render(args: MediaArgs) -> tuple[pathlib.Path, pathlib.Path]:
    from PIL import Image

    from petcat_sim.render import FrameGrabber
    from petcat_sim.video import KinematicReplay

    out_dir = REPO / args.out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        mcap = pathlib.Path(tmp) / "life.mcap"
        run = [sys.executable, str(REPO / "bringup" / "run_all.py"), "--clock", "lockstep",
               "--duration", str(args.minutes * 60), "--seed", str(args.seed), "--quiet",
               "--record", str(mcap)]
        print("running:", " ".join(run[1:]), flush=True)
        subprocess.run(run, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
        poses = read_poses(mcap)
    if not poses:
        raise RuntimeError("the recording has no robot state to film")
    stamps = np.array([p[0] for p in poses])
    start = liveliest_window(stamps, np.array([p[2] for p in poses]), args.clip_seconds)
    replay = KinematicReplay()
    grabber = FrameGrabber(replay.model, args.width, args.height, camera="follow")
    frames = []
    try:
        for t in np.arange(start, start + args.clip_seconds, 1.0 / args.fps):
            _, joints, position, orientation, ball = poses[int(np.searchsorted(stamps, t))]
            frames.append(Image.fromarray(grabber(replay.pose(joints, position, orientation,
                                                              ball))))
    finally:
        grabber.close()
    gif, png = out_dir / "petcat.gif", out_dir / "petcat.png"
    palette = [f.quantize(colors=64, method=Image.Quantize.MEDIANCUT) for f in frames]
    palette[0].save(gif, save_all=True, append_images=palette[1:],
                    duration=int(1000 / args.fps), loop=0, optimize=True)
    frames[len(frames) // 2].save(png, optimize=True)
    print(f"wrote {gif} ({len(frames)} frames from t = {start:.1f} s, "
          f"{gif.stat().st_size / 1e6:.2f} MB) and {png}", flush=True)
    return gif, png
