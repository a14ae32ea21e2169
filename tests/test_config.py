"""run_all.py --config: the params file is checked against the nodes' parameter tables
before anything starts, its overrides reach the running nodes, and the committed default
file is what scripts/write_default_config.py generates."""

from __future__ import annotations

import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml
from helpers import REPO

from bringup import node_config
from bringup.child import stop_processes
from bringup.node_config import DEFAULT_PATH, NODE_TABLES, RUN_ALL_FLAGS, render_default
from petcat_brain.params import BrainParams
from petcat_runtime.params import ConfigError
from petcat_sim.runner import SimConfig
from petcat_skills.params import ExecutorConfig

RUN_ALL = REPO / "bringup" / "run_all.py"


def _file(**sections: dict[str, object]) -> dict[str, object]:
    return {node: {"ros__parameters": params} for node, params in sections.items()}


# --------------------------------------------------------------------------- default file


def test_the_committed_default_file_is_what_the_script_writes():
    assert DEFAULT_PATH.read_text() == render_default(), (
        "bringup/config/default.yaml is out of date: run python scripts/write_default_config.py")
    out = subprocess.run([sys.executable, str(REPO / "scripts" / "write_default_config.py"),
                          "--check"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_default_file_holds_every_parameter_at_its_default_with_its_description():
    text = DEFAULT_PATH.read_text()
    comments = " ".join(line.strip().removeprefix("#").strip() for line in text.splitlines())
    values = node_config.load(DEFAULT_PATH)
    assert list(values) == list(NODE_TABLES) == ["petcat_sim", "skill_executor", "brain"]
    for node, table in NODE_TABLES.items():
        for spec in table.specs():
            assert spec.doc in comments, (node, spec.name)
            if (node, spec.name) in RUN_ALL_FLAGS:  # documented, but left to the flag
                assert f"# {spec.name}: " in text and spec.name not in values[node]
            else:
                assert values[node][spec.name] == spec.default, (node, spec.name)
    # Each node gets exactly its defaults from it.
    assert SimConfig.from_values(values["petcat_sim"]) == SimConfig()
    assert ExecutorConfig.from_values(values["skill_executor"]) == ExecutorConfig()
    assert BrainParams.from_values(values["brain"]) == BrainParams()
    assert all(len(line) <= 100 for line in text.splitlines())


def test_run_all_flags_are_the_parameters_run_all_passes_itself():
    from bringup.run_all import node_specs, parse_args

    nodes = {"sim": SimConfig.node_name, "skills": ExecutorConfig.node_name,
             "brain": BrainParams.node_name}
    passed = set()
    specs = node_specs(parse_args(["--viewer"]))
    # The robot-state publisher has no parameter table: it is passed use_sim_time only.
    (robot_state,) = [s for s in specs if s.name == "robot_state"]
    assert [a for a in robot_state.argv if ":=" in a] == ["use_sim_time:=true"]
    for spec in (s for s in specs if s.name in nodes):
        argv = spec.argv
        passed |= {(nodes[spec.name], argv[i + 1].split(":=")[0])
                   for i, a in enumerate(argv[:-1]) if a == "-p"}
    passed -= {(n, "use_sim_time") for n in nodes.values()}
    assert passed == {key for key, flag in RUN_ALL_FLAGS.items() if flag != "--duration"}


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        (_file(petcat_sim={"state_rate_hz": 500.0}), r"petcat_sim\.state_rate_hz = 500\.0 is "
         r"outside \[1, 250\]"),
        (_file(petcat_sim={"state_rate_hz": 100}), r"petcat_sim\.state_rate_hz = 100 must be "
         r"written as a floating-point number \(100\.0\)"),
        (_file(petcat_sim={"real_time_factor": math.inf}), r"petcat_sim\.real_time_factor .* "
         "finite"),
        (_file(petcat_sim={"scene": "kitchen"}), r"petcat_sim\.scene = 'kitchen' is not one of "
         r"\['living_room', 'flat'\]"),
        (_file(petcat_sim={"state_rate": 50.0}), r"petcat_sim\.state_rate: petcat_sim has no "
         "parameter 'state_rate'; its parameters are: clock_mode, state_rate_hz"),
        (_file(skill_executor={"models_dir": None}), r"skill_executor\.models_dir = None must "
         "be a string"),
        (_file(skill_executor={"control_rate_hz": 20.0, "stale_timeout": 0.04}),
         r"skill_executor\.stale_timeout = 0\.04 s must exceed one control period"),
        (_file(brain={"forced_mode": "SLEEPY"}), r"brain\.forced_mode = 'SLEEPY': unknown mode "
         "'SLEEPY'; valid modes are RESTING"),
        (_file(brain={"decision_period": [1.0]}), r"brain\.decision_period = \[1\.0\] must be a "
         "string or a number"),
        (_file(brain={"decision_period": "soon"}), r"brain\.decision_period 'soon' is neither "
         "'stochastic'"),
        (_file(brain={"use_sim_time": "yes please"}), r"brain\.use_sim_time = 'yes please' must "
         "be true or false"),
        (_file(**{"/**": {"seed": -1}}), r"petcat_sim\.seed = -1 is outside \[0, 2147483647\]"),
        (_file(**{"/**": {"sed": 1}}), r"/\*\*\.sed: no node has a parameter 'sed'"),
        (_file(sim={"seed": 1}), "unknown node section 'sim'; the nodes are: petcat_sim, "
         r"skill_executor, brain, /\*\*"),
        ({"brain": {"seed": 1}}, "section 'brain' must hold exactly one key, ros__parameters"),
        (None, "no node sections"),
    ],
)
def test_a_bad_config_names_the_node_and_the_key(data, needle):
    with pytest.raises(ConfigError, match=needle):
        node_config.validate(data)


def test_what_each_node_receives_merges_the_wildcard_section_then_its_own():
    got = node_config.validate({
        "/**": {"ros__parameters": {"seed": 3, "use_sim_time": True}},
        "/brain": {"ros__parameters": {"seed": 4, "forced_mode": "playing",
                                       "decision_period": 2}},
    })
    assert got["petcat_sim"] == {"use_sim_time": True, "seed": 3}
    assert got["skill_executor"] == {"use_sim_time": True}  # has no seed: not its business
    assert got["brain"] == {"use_sim_time": True, "seed": 4, "forced_mode": "playing",
                            "decision_period": 2}
    params = BrainParams.from_values({k: v for k, v in got["brain"].items()
                                      if k != "use_sim_time"})
    assert params.forced_mode == "PLAYING" and params.fixed_period == 2.0


def test_bad_config_exits_2_naming_the_key_before_starting_anything(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_file(petcat_sim={"clock_mode": "fast"},
                                        brain={"seed": 1})))
    started = time.monotonic()
    out = subprocess.run([sys.executable, str(RUN_ALL), "--config", str(bad), "--duration",
                          "1"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "petcat_sim.clock_mode = 'fast' is not one of ['realtime', 'lockstep']" in out.stderr
    assert str(bad) in out.stderr
    assert "ROS_DOMAIN_ID" not in out.stdout  # main() never ran: no node was started
    assert time.monotonic() - started < 30


def test_a_sim_duration_in_the_config_is_refused_in_favour_of_the_flag(tmp_path):
    bad = tmp_path / "duration.yaml"
    bad.write_text(yaml.safe_dump(_file(petcat_sim={"duration": 5.0})))
    out = subprocess.run([sys.executable, str(RUN_ALL), "--config", str(bad)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "petcat_sim.duration: use run_all.py --duration" in \
        out.stderr, out.stdout + out.stderr


# --------------------------------------------------------------------------- on the graph


def _pids_with(needle: str) -> list[int]:
    """Processes whose command line holds ``needle`` (the run's unique config path)."""
    pids = []
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if needle in cmdline:
            pids.append(int(entry.name))
    return pids


@pytest.mark.ros
def test_config_overrides_reach_the_running_nodes(tmp_path, ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import String

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import qos

    config = tmp_path / "override.yaml"
    config.write_text(yaml.safe_dump(_file(petcat_sim={"state_rate_hz": 50.0},
                                           skill_executor={"stale_timeout": 0.2},
                                           brain={"forced_mode": "PLAYING"})))
    log = (tmp_path / "run_all.log").open("w+")
    proc = subprocess.Popen([sys.executable, str(RUN_ALL), "--config", str(config), "--quiet",
                             "--duration", "120"], cwd=tmp_path, stdout=log,
                            stderr=subprocess.STDOUT)
    node = rclpy.create_node("config_probe", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    modes: list[str] = []
    node.create_subscription(String, topics.MODE, lambda m: modes.append(m.data), qos.LATCHED)

    def spin_until(done, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            assert proc.poll() is None, f"run_all exited with {proc.returncode}"
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
            executor.spin_once(timeout_sec=0.05)

    def parameter(node_name: str, name: str) -> object:
        client = AsyncParameterClient(node, node_name)
        spin_until(client.services_are_ready, 60.0, f"{node_name}'s parameter services")
        # A reply sent before the node has matched our reply reader is dropped ("failed to
        # send response (timeout)", seen once under a busy core): ask again, the get is
        # idempotent.
        deadline = time.monotonic() + 30.0
        while True:
            future = client.get_parameters([name])
            try:
                spin_until(future.done, 3.0, f"{node_name}.{name}")
                break
            except AssertionError:
                assert proc.poll() is None, f"run_all exited with {proc.returncode}"
                assert time.monotonic() < deadline, f"no reply for {node_name}.{name} in 30 s"
        return future.result().values[0]

    try:
        spin_until(lambda: "PLAYING" in modes, 90.0, "/petcat/mode PLAYING from the brain")
        assert modes[0] == "PLAYING"  # forced from the start, not switched to later
        assert parameter("petcat_sim", "state_rate_hz").double_value == 50.0
        assert parameter("skill_executor", "stale_timeout").double_value == 0.2
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
        assert _pids_with(str(config)) == [], "a node outlived run_all"
    finally:
        executor.shutdown()
        node.destroy_node()
        stop_processes([proc], grace=(10.0, 3.0, 3.0))
        for pid in _pids_with(str(config)):  # only the nodes this run started
            os.kill(pid, signal.SIGKILL)
        log.seek(0)
        print(log.read()[-4000:])
        log.close()
