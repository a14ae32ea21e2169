"""scripts/tune_get_up.py, tiny: a CMA-ES generation runs, scores and writes keyframes that
stay inside the range a real Go1 may be sent (the real tuning: 144 candidates x 60 falls)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np

from petcat_msgs_py import robot
from petcat_skills import keyframes

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_a_tiny_tuning_run_writes_keyframes_inside_the_go1_range(tmp_path):
    out = tmp_path / "tune.json"
    proc = subprocess.run(
        [sys.executable, "scripts/tune_get_up.py", "--generations", "1", "--popsize", "4",
         "--n", "2", "--check-n", "2", "--sigma", "0.5", "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads(out.read_text())
    assert result["curve"] and result["check_best"]["success_rate"] >= 0.0
    frames = keyframes.GetUpKeyframes(**result["keyframes"])
    for side in (-1, 1):
        pose = keyframes.righting_pose(side, (frames.right_hip, frames.right_thigh,
                                              frames.right_calf),
                                       (frames.push_hip, frames.push_thigh, frames.push_calf))
        assert not robot.outside_enforce_range(pose).any(), pose
    ticks = [v for k, v in result["keyframes"].items() if k.endswith("_ticks")]
    assert all(isinstance(v, int) for v in ticks)
    assert np.isfinite(result["best_train"]["cost"])
