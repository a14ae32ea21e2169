"""The body-velocity estimator: measured inputs only, its history, its file format, and the
training script's smoke run."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from helpers import REPO

from petcat_msgs_py import robot
from petcat_runtime import manifest
from petcat_sim.physics import PhysicsCore
from petcat_skills import velocity_estimator as ve
from petcat_skills.walk import train_velocity_estimator  # noqa: E402
from petcat_skills.walk.env import WalkEnv, eval_config


@pytest.fixture(scope="module")
def state():
    core = PhysicsCore("flat", seed=0)
    return core.state()


def _exported(tmp_path, meta: ve.EstimatorMetadata | None = None):
    path = tmp_path / ve.MODEL_NAME
    ve.export_estimator(ve.VelocityNet((16,)), meta or ve.EstimatorMetadata(), path)
    return path


def test_the_estimator_reads_no_odometry_twist(state):
    moving = dataclasses.replace(state, base=dataclasses.replace(
        state.base, linear_velocity=np.array([1.0, -0.5, 0.2])))
    np.testing.assert_array_equal(ve.frame_features(state), ve.frame_features(moving))
    assert ve.frame_features(state).shape == (ve.FRAME_SIZE,)


def test_history_starts_full_shifts_and_skips_non_finite_readings(state):
    est = ve.VelocityEstimator()
    est.update(state)
    frames = est.window.reshape(ve.HISTORY, ve.FRAME_SIZE)
    assert np.all(frames == frames[0])  # a fresh start repeats the first reading
    bent = dataclasses.replace(state, joints=dataclasses.replace(
        state.joints, position=state.joints.position + 0.1))
    est.update(bent)
    frames = est.window.reshape(ve.HISTORY, ve.FRAME_SIZE)
    np.testing.assert_allclose(frames[-1], ve.frame_features(bent))
    np.testing.assert_allclose(frames[-2], ve.frame_features(state))
    broken = dataclasses.replace(state, joints=dataclasses.replace(
        state.joints, velocity=np.full(12, np.nan)))
    before = est.window
    est.update(broken)
    np.testing.assert_array_equal(est.window, before)


def test_export_and_load_round_trip(tmp_path, state):
    est = ve.load_estimator_file(_exported(tmp_path))
    est.update(state)
    v = est.velocity
    assert v.shape == (3,) and np.all(np.isfinite(v))


@pytest.mark.parametrize(("field", "value"), [("history", 4), ("format", "other/9"),
                                              ("control_dt", 0.01)])
def test_a_mismatched_file_is_refused_by_field(tmp_path, field, value):
    path = tmp_path / ve.MODEL_NAME
    meta = ve.EstimatorMetadata()
    torch.jit.save(torch.jit.script(ve.VelocityNet((16,)).eval()), str(path), _extra_files={
        ve.METADATA_FILE: json.dumps({**dataclasses.asdict(meta), field: value})})
    with pytest.raises(ve.EstimatorFormatError, match=field):
        ve.load_estimator_file(path)


def test_a_file_that_is_not_an_estimator_is_refused(tmp_path):
    path = tmp_path / ve.MODEL_NAME
    path.write_bytes(b"not torchscript")
    with pytest.raises(ve.EstimatorFormatError, match="not a loadable TorchScript"):
        ve.load_estimator_file(path)


def test_a_tampered_model_is_refused_by_the_manifest(tmp_path):
    path = _exported(tmp_path)
    (tmp_path / manifest.MANIFEST_NAME).write_text(json.dumps({"models": {}}))
    manifest.record(ve.MODEL_NAME, {"command": "python scripts/train_velocity_estimator.py"},
                    tmp_path)
    ve.load_estimator(models_dir=tmp_path)
    path.write_bytes(path.read_bytes() + b"\0")
    with pytest.raises(manifest.ModelIntegrityError, match="tampered"):
        ve.load_estimator(models_dir=tmp_path)


def test_the_walk_env_observes_the_estimate_not_the_odometry(tmp_path):
    est = ve.load_estimator_file(_exported(tmp_path))
    env = WalkEnv(eval_config(fixed_command=(0.5, 0.0, 0.0)), seed=0, velocity_estimator=est)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(robot.NUM_JOINTS))
    np.testing.assert_allclose(obs[:3], est.velocity, atol=1e-6)


def test_training_smoke_run_writes_every_output(tmp_path):
    run_dir = tmp_path / "run"
    models_before = sorted((REPO / "models").iterdir())
    manifest_before = (REPO / "models" / manifest.MANIFEST_NAME).read_text()
    assert train_velocity_estimator.main(["--smoke", "--run-dir", str(run_dir)]) == 0
    for name in ("rounds.csv", "learning_curve.png", "report.json", ve.MODEL_NAME):
        assert (run_dir / name).is_file(), name
    report = json.loads((run_dir / "report.json").read_text())
    assert [r["round"] for r in report["rounds"]] == [0, 1]
    assert report["rounds"][1]["samples"] == 2 * report["args"]["steps_per_round"]
    assert set(report["final_check"]["rmse_m_s"]) == {"vx", "vy", "vz"}
    ve.load_estimator_file(run_dir / ve.MODEL_NAME)  # the exported file loads
    assert sorted((REPO / "models").iterdir()) == models_before  # smoke never installs
    assert (REPO / "models" / manifest.MANIFEST_NAME).read_text() == manifest_before
