"""System ROS 2 Jazzy install: the venv reuses /opt/ros/jazzy's rclpy, no second copy.

What can be proven without a ROS install (here): the Makefile's setup recipe for a sourced
Jazzy (``ROS_DISTRO=jazzy``) makes the venv with ``--system-site-packages`` and installs
every extra except ``ros``; without it, the pip wheels come in; and the ROS wheels live in
the ``ros`` extra only, so nothing else pulls them in. What needs a machine with Jazzy
sourced (skipped elsewhere, with the reason): rclpy and the message packages resolve to
/opt/ros/jazzy, and the venv holds no ROS distribution of its own.
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

# Python 3.11+ (pyproject.toml is read as TOML; 3.10 has no TOML reader in the stdlib).
tomllib = pytest.importorskip("tomllib", reason="tomllib is Python 3.11+")

REPO = pathlib.Path(__file__).resolve().parents[1]
ROS_REQUIREMENT = re.compile(r"^(ros-jazzy-|rclpy\b|rosidl|rmw)", re.IGNORECASE)


def _dry_run_setup(tmp_path: pathlib.Path, ros_distro: str | None) -> str:
    if shutil.which("make") is None:
        pytest.skip("GNU make is not installed")
    env = {k: v for k, v in os.environ.items() if k != "ROS_DISTRO"}
    if ros_distro is not None:
        env["ROS_DISTRO"] = ros_distro
    # A fresh VENV path, so the recipe is printed even where .venv is set up already.
    out = subprocess.run(["make", "-n", "setup", f"VENV={tmp_path / 'venv'}"], cwd=REPO,
                         env=env, capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return out.stdout


def _venv_line(recipe: str) -> str:
    return next(line for line in recipe.splitlines() if " -m venv " in line)


def _extras(recipe: str) -> set[str]:
    match = re.search(r'pip install [^\n]*-e "\.\[([^\]]*)\]"', recipe)
    assert match, recipe
    return set(match.group(1).split(","))


def _optional_groups() -> dict[str, list[str]]:
    with open(REPO / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["project"]["optional-dependencies"]


def test_sourced_jazzy_uses_the_system_packages(tmp_path):
    recipe = _dry_run_setup(tmp_path, "jazzy")
    assert "--system-site-packages" in _venv_line(recipe), recipe
    extras = _extras(recipe)
    assert "ros" not in extras, recipe
    # Everything else is still installed (dev tools, training, recording).
    assert extras == set(_optional_groups()) - {"ros"}, recipe


@pytest.mark.parametrize("ros_distro", [None, "humble"])
def test_without_jazzy_the_pip_wheels_are_the_default(tmp_path, ros_distro):
    recipe = _dry_run_setup(tmp_path, ros_distro)
    assert "--system-site-packages" not in _venv_line(recipe), recipe
    assert _extras(recipe) == set(_optional_groups()), recipe


def test_ros_wheels_come_only_with_the_ros_extra():
    with open(REPO / "pyproject.toml", "rb") as f:
        project = tomllib.load(f)["project"]
    groups = {"(core)": project["dependencies"], **project["optional-dependencies"]}
    where = {name: [r for r in reqs if ROS_REQUIREMENT.match(r)] for name, reqs in groups.items()}
    assert where["ros"], "the ros extra must hold the ROS 2 wheels"
    assert not any(reqs for name, reqs in where.items() if name != "ros"), where


def test_a_sourced_jazzy_provides_rclpy():
    """On a machine with /opt/ros/jazzy sourced (run `make test` there)."""
    if os.environ.get("ROS_DISTRO") != "jazzy" or not pathlib.Path("/opt/ros/jazzy").is_dir():
        pytest.skip("no sourced ROS 2 Jazzy here (source /opt/ros/jazzy/setup.bash first): "
                    "the system-install path is only checked where it exists")
    import importlib.metadata

    import rclpy
    import sensor_msgs

    for module in (rclpy, sensor_msgs):
        assert pathlib.Path(module.__file__).resolve().is_relative_to("/opt/ros/jazzy"), (
            f"{module.__name__} imported from {module.__file__}, not /opt/ros/jazzy")
    in_venv = [d.metadata["Name"] for d in importlib.metadata.distributions()
               if ROS_REQUIREMENT.match(d.metadata["Name"] or "")
               and pathlib.Path(str(d.locate_file(""))).resolve().is_relative_to(sys.prefix)]
    assert not in_venv, f"a second copy of ROS packages in the venv {sys.prefix}: {in_venv}"
