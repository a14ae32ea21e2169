"""The URDF and its forward kinematics: in sync with the MJCF, and the same poses as MuJoCo."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
from helpers import REPO  # noqa: E402

from petcat_msgs_py import robot, topics
from petcat_msgs_py.description import (
    Transform,
    compose,
    matrix_to_quat,
    matrix_to_rpy,
    moving_transforms,
    parse_urdf,
    rpy_to_matrix,
    static_transforms,
    urdf_text,
)
from petcat_msgs_py.types import quat_to_matrix
from petcat_sim.scene import load_model
from petcat_sim.urdf import SITE_FRAMES, build_urdf


def test_the_committed_urdf_is_the_one_the_model_generates() -> None:
    assert urdf_text() == build_urdf(), "run python scripts/write_urdf.py and commit the file"
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "write_urdf.py"), "--check"],
                         capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_urdf_has_every_contract_joint_with_its_limits_and_the_contract_frames() -> None:
    root = ET.fromstring(urdf_text())
    joints = {j.get("name"): j for j in root.findall("joint") if j.get("type") == "revolute"}
    assert sorted(joints) == sorted(robot.JOINT_NAMES)
    for i, name in enumerate(robot.JOINT_NAMES):
        limit = joints[name].find("limit")
        assert float(limit.get("lower")) == pytest.approx(robot.JOINT_LOWER[i])
        assert float(limit.get("upper")) == pytest.approx(robot.JOINT_UPPER[i])
        assert float(limit.get("effort")) == pytest.approx(robot.EFFORT_LIMIT[i])
    description = parse_urdf(urdf_text())
    assert description.root == topics.BASE_FRAME
    assert {topics.IMU_FRAME, "FR_foot", "FL_foot", "RR_foot", "RL_foot"} <= set(description.links)
    mass = sum(float(m.get("value")) for m in root.iter("mass"))
    model = load_model("flat")
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    assert mass == pytest.approx(model.body_subtreemass[trunk], rel=1e-6)
    # The cat look is part of the description: visuals with the coat colours, more than the
    # collision set.
    assert len(root.findall("link/visual")) > len(root.findall("link/collision"))


def test_rotation_conversions_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        rpy = rng.uniform([-np.pi, -np.pi / 2 + 1e-3, -np.pi], [np.pi, np.pi / 2 - 1e-3, np.pi])
        rot = rpy_to_matrix(rpy)
        np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(rot)), rot, atol=1e-9)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(rot)), rot, atol=1e-9)


def test_the_tf_tree_gives_the_poses_mujoco_computes() -> None:
    model = load_model("flat")
    data = mujoco.MjData(model)
    description = parse_urdf(urdf_text())
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(robot.JOINT_LOWER, robot.JOINT_UPPER)
        base = rng.normal(size=3)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        data.qpos[:3], data.qpos[3:7], data.qpos[7:19] = base, quat, q
        mujoco.mj_kinematics(model, data)
        edges = [Transform(topics.ODOM_FRAME, topics.BASE_FRAME, base, quat)]
        edges += moving_transforms(description, dict(zip(robot.JOINT_NAMES, q, strict=True)))
        edges += static_transforms(description)
        poses = compose(edges, topics.ODOM_FRAME)
        assert set(poses) == {topics.ODOM_FRAME, *description.links}
        for body in range(1, model.nbody):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
            frame = topics.BASE_FRAME if name == "trunk" else name
            pos, rot = poses[frame]
            np.testing.assert_allclose(pos, data.xpos[body], atol=1e-6, err_msg=frame)
            np.testing.assert_allclose(rot, data.xmat[body].reshape(3, 3), atol=1e-6)
        for site in range(model.nsite):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, site)
            if name in SITE_FRAMES:
                np.testing.assert_allclose(poses[SITE_FRAMES[name]][0], data.site_xpos[site],
                                           atol=1e-6, err_msg=name)


def test_bad_input_is_named() -> None:
    with pytest.raises(KeyError, match="FR_hip_joint"):
        moving_transforms(parse_urdf(urdf_text()), {})
    with pytest.raises(ValueError, match="prismatic"):
        parse_urdf('<robot name="r"><link name="a"/><link name="b"/><joint name="j" '
                   'type="prismatic"><parent link="a"/><child link="b"/></joint></robot>')
