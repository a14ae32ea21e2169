"""A recorded run carries a complete TF tree in sim time, with the sim's own poses.

Runs the graph (lockstep, no brain) with --record and reads the MCAP back with
mcap-ros2-support.
"""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pytest
from helpers import REPO  # noqa: E402

from bringup.child import stop_processes  # noqa: E402
from petcat_msgs_py import robot, topics  # noqa: E402
from petcat_msgs_py.description import Transform, compose, parse_urdf, urdf_text  # noqa: E402
from petcat_sim.scene import load_model  # noqa: E402

mcap_ros2_reader = pytest.importorskip("mcap_ros2.reader", reason="mcap-ros2-support (dev extra)")
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> dict[str, list]:
    out = tmp_path_factory.mktemp("tf") / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, str(REPO / "bringup" / "run_all.py"), "--clock", "lockstep",
         "--no-brain", "--duration", "3", "--seed", "4", "--quiet", "--record", str(out)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        text, _ = proc.communicate(timeout=240)
    finally:
        stop_processes([proc], (10.0, 3.0, 3.0))
    assert proc.returncode == 0, text
    seen: dict[str, list] = {}
    for m in mcap_ros2_reader.read_ros2_messages(str(out)):
        seen.setdefault(m.channel.topic, []).append((m.log_time_ns, m.ros_msg))
    return seen


def test_log_time_is_the_graphs_sim_clock(recording) -> None:
    clock = [(t, _ns(msg.clock)) for t, msg in recording[topics.CLOCK]]
    assert all(t == c for t, c in clock), "a /clock message is logged at its own time"
    # A lockstep run's last periods go by fast: a recorder behind on a loaded machine can
    # miss them when the sim stops (the end of the run is not what this test is about).
    assert clock[-1][1] >= 1.0e9, f"recorded /clock ends at {clock[-1][1] * 1e-9:.3f} s"
    assert clock[0][1] == 0, "the sim held t = 0 until the recorder had subscribed"
    times = [t for t, msg in recording[topics.JOINT_STATES]]
    assert times == sorted(times)
    for t, msg in recording[topics.JOINT_STATES]:
        # Logged on the graph's clock: never before its own stamp, and behind it only by
        # how late the recorder received it (a wall-clock log_time would be ~1.8e9 s off).
        assert 0 <= t - _ns(msg.header.stamp) <= 1e9, (t, msg.header)
        assert t <= clock[-1][1] + robot.CONTROL_DT * 1e9


def test_every_state_stamp_has_a_complete_tf_tree_with_the_sims_poses(recording) -> None:
    description = parse_urdf(urdf_text())
    (_, robot_description), = recording["/robot_description"]
    assert robot_description.data == urdf_text()
    (_, static), = recording["/tf_static"]
    static_edges = [_edge(t) for t in static.transforms]
    by_stamp: dict[int, list[Transform]] = {}
    for _, msg in recording["/tf"]:
        for t in msg.transforms:
            by_stamp.setdefault(_ns(t.header.stamp), []).append(_edge(t))
    states = {_ns(m.header.stamp): m for _, m in recording[topics.JOINT_STATES]}
    odoms = {_ns(m.header.stamp): m for _, m in recording[topics.ODOM]}
    both = sorted(set(states) & set(odoms))
    # Best-effort state may drop samples on a loaded machine (93 of 150 seen with both
    # cores busy); every instant that has both must have the whole tree.
    assert len(both) >= 30, f"only {len(both)} instants with both state messages"
    model = load_model("flat")
    data = mujoco.MjData(model)
    feet = {leg: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, leg)
            for leg in robot.LEG_NAMES}
    for stamp in both:
        poses = compose(by_stamp.get(stamp, []) + static_edges, topics.ODOM_FRAME)
        missing = set(description.links) - set(poses)
        assert not missing, f"at {stamp * 1e-9:.3f} s the TF tree misses {sorted(missing)}"
        pose = odoms[stamp].pose.pose
        data.qpos[:3] = pose.position.x, pose.position.y, pose.position.z
        o = pose.orientation
        data.qpos[3:7] = o.w, o.x, o.y, o.z
        data.qpos[7:19] = states[stamp].position
        mujoco.mj_kinematics(model, data)
        for leg, site in feet.items():
            np.testing.assert_allclose(poses[f"{leg}_foot"][0], data.site_xpos[site], atol=1e-6)


def _edge(t) -> Transform:
    tr, q = t.transform.translation, t.transform.rotation
    return Transform(t.header.frame_id, t.child_frame_id, np.array([tr.x, tr.y, tr.z]),
                     np.array([q.w, q.x, q.y, q.z]))
