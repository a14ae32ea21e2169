"""The project's own Go1 MJCF against the Go1's published physical facts, and the room."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from petcat_msgs_py import robot, topics
from petcat_msgs_py.types import quat_to_matrix
from petcat_sim import scene


@pytest.fixture(scope="module")
def flat_model() -> mujoco.MjModel:
    return scene.load_model("flat")


def _inertia_matrix(quat, diag) -> np.ndarray:
    r = quat_to_matrix(np.asarray(quat, dtype=float))
    return r @ np.diag(diag) @ r.T


def test_bodies_masses_and_inertias_match_reference(flat_model, reference_dir) -> None:
    facts = json.loads((reference_dir / "go1_parameters.json").read_text())
    m = flat_model
    for body in facts["bodies"]:
        b = m.body(body["name"])
        assert m.body_mass[b.id] == pytest.approx(body["mass"], rel=1e-6), body["name"]
        np.testing.assert_allclose(m.body_ipos[b.id], body["com_pos"], atol=1e-7,
                                   err_msg=body["name"])
        if body["parent"] != "world":
            np.testing.assert_allclose(m.body_pos[b.id], body["pos"], atol=1e-9)
        ours = _inertia_matrix(m.body_iquat[b.id], m.body_inertia[b.id])
        theirs = _inertia_matrix(body["inertia_quat"], body["diag_inertia"])
        np.testing.assert_allclose(ours, theirs, atol=1e-8, err_msg=body["name"])


def test_joints_match_reference(flat_model, reference_dir) -> None:
    facts = json.loads((reference_dir / "go1_parameters.json").read_text())
    m = flat_model
    for joint in facts["joints"]:
        if joint["name"] is None:
            continue
        j = m.joint(joint["name"])
        dof = j.dofadr[0]
        np.testing.assert_allclose(m.jnt_range[j.id], joint["range"], atol=1e-9)
        np.testing.assert_allclose(m.jnt_axis[j.id], joint["axis"])
        assert m.dof_armature[dof] == pytest.approx(joint["armature"])
        assert m.dof_damping[dof] == pytest.approx(joint["damping"])
        assert m.dof_frictionloss[dof] == pytest.approx(joint["frictionloss"])
    assert [m.joint(i).name for i in range(1, 13)] == list(robot.JOINT_NAMES)


def test_collision_primitives_match_reference(flat_model, reference_dir) -> None:
    facts = json.loads((reference_dir / "go1_parameters.json").read_text())
    m = flat_model
    type_ids = {"plane": 0, "sphere": 2, "capsule": 3, "cylinder": 5, "box": 6}
    ours = []
    for g in range(m.ngeom):
        if m.geom_contype[g] or m.geom_conaffinity[g]:
            body = m.body(m.geom_bodyid[g]).name
            ours.append((body, int(m.geom_type[g]), tuple(np.round(m.geom_size[g], 6)),
                         tuple(np.round(m.geom_pos[g], 6)), int(m.geom_condim[g])))
    theirs = [
        (g["body"], type_ids[g["type"]], tuple(np.round(g["size"], 6)),
         tuple(np.round(g["pos"], 6)), g["condim"])
        for g in facts["collision_geoms"]
    ]
    assert sorted(ours) == sorted(theirs)


def test_effort_limits_and_sites(flat_model, reference_dir) -> None:
    facts = json.loads((reference_dir / "go1_parameters.json").read_text())
    m = flat_model
    for act in facts["actuators"]:
        a = m.actuator(act["name"])
        np.testing.assert_allclose(m.actuator_forcerange[a.id], act["forcerange"])
    for site in facts["sites"]:
        np.testing.assert_allclose(m.site(site["name"]).pos, site["pos"], atol=1e-9)
    assert m.opt.timestep == pytest.approx(facts["option"]["timestep"])
    assert m.opt.iterations == facts["option"]["iterations"]


def test_total_mass_and_actuator_order(flat_model) -> None:
    assert sum(flat_model.body_mass[1:14]) == pytest.approx(12.74, abs=0.01)
    names = [flat_model.actuator(i).name for i in range(flat_model.nu)]
    assert [n + "_joint" for n in names] == list(robot.JOINT_NAMES)


def test_cat_look_is_massless_and_contact_free(flat_model) -> None:
    m = flat_model
    looks = [g for g in range(m.ngeom) if m.geom_group[g] == 1]
    assert len(looks) >= 8  # coat, head, muzzle, ears, eyes, tail
    assert all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 for g in looks)


def test_living_room_entities_are_in_the_model_and_tagged() -> None:
    m = scene.load_model("living_room")
    tags = {t for e in scene.ENTITIES for t in e.tags}
    assert {"soft", "elevated", "warm", "play"} <= tags <= set(topics.ENTITY_TAGS)
    for e in scene.ENTITIES:
        assert m.geom(e.name).id >= 0
    couch = scene.ENTITY_BY_NAME["couch"]
    assert {"soft", "elevated"} <= set(couch.tags)
    walls = [e for e in scene.ENTITIES if e.name.startswith("wall_")]
    assert len(walls) == 4
    assert max(abs(c) for e in walls for c in e.center[:2]) == pytest.approx(scene.ROOM_HALF)


def test_unknown_scene_is_refused() -> None:
    with pytest.raises(ValueError, match="living_room"):
        scene.build_mjcf("garden")
