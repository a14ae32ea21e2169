"""scripts/eval_sim2sim.py --smoke: every skill evaluation runs in the shifted physics and
reports what it drew (the README's table comes from the full run)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_every_evaluation_runs_in_the_shifted_physics_with_its_draws_recorded(tmp_path):
    proc = subprocess.run(
        [sys.executable, "scripts/eval_sim2sim.py", "--smoke", "--physics", "shifted",
         "--jobs", "1", "--out-dir", str(tmp_path)],
        cwd=REPO, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "| evaluation | nominal physics | shifted physics |" in proc.stdout
    report = json.loads((tmp_path / "sim2sim.json").read_text())
    assert set(report["results"]) == {"walk", "get_up", "crouch", "transitions"}
    assert all(set(r) == {"shifted"} for r in report["results"].values())
    walk = json.loads((tmp_path / "walk_shifted.json").read_text())
    assert walk["summary"]["physics"] == "shifted"
    draws = [row["student"]["physics"] for row in walk["grid"]["latency_0"]]
    assert len({d["friction"] for d in draws}) == len(draws)  # one draw per grid command
    get_up = json.loads((tmp_path / "get_up_shifted.json").read_text())
    assert all(0.4 <= r["physics"]["friction"] <= 1.2 for r in get_up["get_up_runs"])
    trials = json.loads((tmp_path / "transitions_shifted.json").read_text())["trials"]
    assert trials and all(0.0 <= t["physics"]["latency_s"] <= 0.04 for t in trials)
    crouch = json.loads((tmp_path / "crouch_shifted.json").read_text())
    assert all("shifted physics" in key for key in crouch["summary"])


def test_unknown_evaluations_are_refused_with_the_choices(tmp_path):
    proc = subprocess.run(
        [sys.executable, "scripts/eval_sim2sim.py", "--only", "backflip",
         "--out-dir", str(tmp_path)], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "unknown evaluation(s) ['backflip']" in proc.stdout
    assert "transitions" in proc.stdout
