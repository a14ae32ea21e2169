"""bringup/measure.py: the helpers the bench and rollout scripts share."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from bringup import measure


def test_percentiles_of_samples_and_of_none():
    stats = measure.percentiles(np.arange(1, 101, dtype=float))
    assert stats["n"] == 100 and stats["max"] == 100.0 and stats["mean"] == 50.5
    assert stats["p50"] == pytest.approx(50.5) and stats["p99"] == pytest.approx(99.01)
    assert measure.p50_p99_max(stats) == "50.50 / 99.01 / 100.00"
    assert measure.percentiles([]) == {"n": 0}
    assert measure.p50_p99_max(measure.percentiles([])) == "no samples"


def test_cpu_seconds_counts_this_process_working_and_rss_is_read():
    before = measure.cpu_seconds(os.getpid())
    end = time.process_time() + 0.05
    while time.process_time() < end:
        pass
    assert measure.cpu_seconds(os.getpid()) - before >= 0.03
    assert measure.peak_rss_mib(os.getpid()) > 1.0


def test_peak_rss_of_a_finished_process_is_none():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    assert measure.peak_rss_mib(proc.pid) is None


def test_private_ros_domain_keeps_one_that_is_set(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "77")
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    assert measure.use_private_ros_domain(20, 70) == "77"
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert 20 <= int(measure.use_private_ros_domain(20, 70)) < 90


def test_table_marks_and_json_file(tmp_path, capsys):
    measure.print_table([("rate", "50.0", "50", True), ("cpu", "12%", "", None),
                         ("latency", "30 ms", "< 20", False)], value_width=8)
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["measure", "result", "target", "ok"]
    assert lines[2].split() == ["rate", "50.0", "50", "yes"]
    assert lines[3].split() == ["cpu", "12%"]
    assert lines[4].split() == ["latency", "30", "ms", "<", "20", "NO"]
    machine = {**measure.machine_record(), "load_average_after": (1.5, 1.0, 1.0)}
    assert measure.load_line(machine).endswith(f"after 1.50 on {os.cpu_count()} CPUs")
    out = tmp_path / "sub" / "bench.json"
    measure.write_json(out, {"machine": machine})
    assert json.loads(out.read_text())["machine"]["cpus"] == os.cpu_count()
    assert capsys.readouterr().out.strip() == f"wrote {out}"
