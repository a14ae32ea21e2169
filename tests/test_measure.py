"""petcat_tools/measure.py: the helpers the bench and rollout scripts share."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import REPO

from petcat_tools import measure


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


def test_the_graph_benchmark_runs_briefly_and_reports_every_figure(tmp_path):
    """scripts/bench_graph.py for 4 s (the README's figures come from 600 s on an idle
    machine): the whole graph comes up, commands flow and every figure is there."""
    pytest.importorskip("rclpy")
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "scripts/bench_graph.py", "--duration", "4",
                           "--warmup", "1", "--out", str(out)], cwd=measure.REPO,
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "p99 <= 2" in proc.stdout and "SCHED_FIFO priority 80" in proc.stdout
    r = json.loads(out.read_text())["result"]
    # The figures are there and commands flowed; whether they meet the targets (50 Hz,
    # RTF 1.0, jitter p99 <= 2 ms) is what the script's table says over 600 s, not a
    # 4 s window on a shared machine (35 Hz seen once).
    assert r["command_rate_hz"] > 0.0 and r["real_time_factor"] > 0.0, r
    assert r["jitter_published_ms"]["n"] > 100 and "over_2ms" in r["jitter_published_ms"]
    assert r["state_published_to_command_published_ms"]["n"] > 100
    assert set(r["cpu_share_of_one_core"]) == {"sim", "skills", "brain"}
    assert r["nodes_restarted_or_missing"] == [] and r["run_all_exit"] == 0


def test_two_processes_never_lease_the_same_ros_domain(tmp_path):
    # The second process starts where the first one's pid points, yet gets another domain.
    script = ("import sys, time, pathlib; sys.path.insert(0, sys.argv[2]);"
              "from petcat_tools import measure;"
              "print(measure.lease_ros_domain(10, 3, pathlib.Path(sys.argv[1])), flush=True);"
              "time.sleep(30)")
    procs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path), str(REPO)],
                              stdout=subprocess.PIPE, text=True) for _ in range(3)]
    try:
        domains = [int(p.stdout.readline()) for p in procs]
        assert sorted(domains) == [10, 11, 12]
        fourth = subprocess.run([sys.executable, "-c", script, str(tmp_path), str(REPO)],
                                capture_output=True, text=True, timeout=30)
        assert fourth.returncode != 0 and "every ROS domain 10..12 is held" in fourth.stderr
        procs[0].kill()
        procs[0].wait()
        again = subprocess.Popen([sys.executable, "-c", script, str(tmp_path), str(REPO)],
                                 stdout=subprocess.PIPE, text=True)
        procs.append(again)
        assert int(again.stdout.readline()) == domains[0]  # a dead holder's lock is free
    finally:
        for p in procs:
            p.kill()
            p.wait()
            p.stdout.close()


def test_the_run_all_domain_is_never_leased(tmp_path):
    with pytest.raises(RuntimeError, match="every ROS domain 42..42"):
        measure.lease_ros_domain(42, 1, tmp_path)
    assert measure.lease_ros_domain(41, 2, tmp_path) == 41
