"""What the default run exposes (issue 8, item 6; docs/exposure.md): bringup/run_all.py
starts every node with DDS discovery on localhost and on its own domain id (42) unless the
user set them, and it keeps what the user set (opening it up is deliberate).

The nodes themselves are replaced by a child that writes its environment down: the run
never joins DDS, so it cannot disturb a graph on domain 42. Discovery really staying on one
host is tests/test_multihost.py::test_localhost_discovery_keeps_the_hosts_apart.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bringup import run_all  # noqa: E402
from bringup.supervisor import NodeSpec  # noqa: E402

ROS_DEFAULT_DOMAIN_ID = "0"


class _QuietMonitor:
    """run_all's Monitor without DDS (the real one joins the domain to read /clock)."""

    sim_time = None

    def __init__(self, live: bool = True) -> None:
        pass

    def spin_once(self, timeout: float) -> None:
        pass

    def tick(self, supervisor) -> None:
        pass

    def close(self) -> None:
        pass

    def summary(self, wall: float, supervisor) -> str:
        return ""


def _child_environment(monkeypatch, tmp_path: pathlib.Path, **env: str) -> dict[str, str]:
    """The ROS_* environment of a node run_all starts, given these variables (others unset)."""
    out = tmp_path / "env.json"
    dump = ("import json, os, sys; json.dump({k: v for k, v in os.environ.items() "
            "if k.startswith('ROS_')}, open(sys.argv[1], 'w'))")
    monkeypatch.setattr(run_all, "node_specs", lambda _args: [
        NodeSpec("probe", [sys.executable, "-c", dump, str(out)], respawn=False)])
    monkeypatch.setattr(run_all, "Monitor", _QuietMonitor)
    monkeypatch.setattr(run_all.signal, "signal", lambda *_a: None)  # keep pytest's handlers
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS"):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    # run_all.main sets these for its children; monkeypatch puts them back afterwards.
    monkeypatch.setenv("PYTHONPATH", os.environ.get("PYTHONPATH", ""))
    monkeypatch.setenv("PYTHONUNBUFFERED", "1")
    assert run_all.main(["--duration", "1.5", "--quiet"]) == 0
    assert out.exists(), "the child run_all started never wrote its environment"
    return json.loads(out.read_text())


def test_the_default_run_discovers_on_localhost_only_on_a_private_domain(monkeypatch,
                                                                         tmp_path, capfd):
    env = _child_environment(monkeypatch, tmp_path)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == run_all.DEFAULT_DOMAIN_ID != ROS_DEFAULT_DOMAIN_ID
    assert "ROS_STATIC_PEERS" not in env
    banner = capfd.readouterr().out
    assert "ROS_DOMAIN_ID=42 discovery=LOCALHOST" in banner


@pytest.mark.parametrize("env", [
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "17"},
    {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
     "ROS_STATIC_PEERS": "192.168.1.20;192.168.1.21"},
])
def test_what_the_user_sets_is_kept(monkeypatch, tmp_path, env):
    got = _child_environment(monkeypatch, tmp_path, **env)
    for name, value in env.items():
        assert got[name] == value
    assert got["ROS_DOMAIN_ID"] == env.get("ROS_DOMAIN_ID", run_all.DEFAULT_DOMAIN_ID)
