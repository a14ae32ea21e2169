"""scripts/eval_transitions.py on a few pairs (the README's figures come from all 144 pairs,
14 seeded trials each): lockstep, so the outcome of each seeded trial is exact."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_walk_stops_and_hands_over_without_a_fall_and_inside_the_go1_range(tmp_path):
    # Before walk wound down, seed 0's walk_1.0 -> stay trial fell (as 13 of 16 falls in two
    # recorded lives did).
    out = tmp_path / "transitions.json"
    proc = subprocess.run(
        [sys.executable, "scripts/eval_transitions.py", "--per-pair", "2", "--jobs", "1",
         "--only-from", "walk_1.0,walk_turning,get_up", "--only-to", "stay,lie_belly",
         "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "falls / trials after each switch" in proc.stdout
    report = json.loads(out.read_text())
    summary = report["summary"]
    assert summary["transitions"] == 12 and summary["falls"] == 0, summary
    assert summary["fell_before_switch"] == 0, summary
    assert summary["commands_outside_go1_range"] == 0, summary
    assert {(t["from"], t["to"]) for t in report["trials"]} == {
        (a, b) for a in ("walk_1.0", "walk_turning", "get_up") for b in ("stay", "lie_belly")}


def test_unknown_skill_names_are_refused_with_the_choices(tmp_path):
    proc = subprocess.run(
        [sys.executable, "scripts/eval_transitions.py", "--only-from", "trot",
         "--out", str(tmp_path / "x.json")],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0
    assert "unknown skill variant(s) ['trot']" in proc.stderr + proc.stdout
    assert "walk_1.0" in proc.stderr + proc.stdout
