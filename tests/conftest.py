"""Shared test fixtures.

Every test run talks DDS on a private domain id, localhost only, so parallel runs and other
ROS 2 graphs on the machine never see each other. Each ROS test gets its own rclpy Context.
"""

from __future__ import annotations

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
from petcat_tools.measure import use_private_ros_domain  # noqa: E402

# Set before anything imports rclpy; child processes inherit it. Leased, so two test
# sessions (or a test session and a benchmark) on one machine never share a domain.
use_private_ros_domain(10, 90)
os.environ.setdefault("MUJOCO_GL", "egl")

SHARED_REFERENCE = REPO.parent / "shared" / "reference"


@pytest.fixture
def ros_context():
    """A fresh, initialised rclpy Context, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture
def reference_dir() -> pathlib.Path:
    """../shared/reference, or skip (third-party data is not part of the project)."""
    if not (SHARED_REFERENCE / "go1_parameters.json").exists():
        pytest.skip(
            f"{SHARED_REFERENCE} is absent: the Go1 reference data lives beside the project, "
            "not in it, so checks against it only run where ../shared exists"
        )
    return SHARED_REFERENCE
