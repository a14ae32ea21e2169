"""run_all's live monitor: time per mode in simulated seconds."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from bringup.monitor import ModeLog  # noqa: E402


def test_a_mode_latched_before_the_first_clock_counts_from_the_first_clock():
    log = ModeLog()
    log.on_mode("RESTING", None)  # the brain latches its mode before the sim's first /clock
    log.on_clock(12.0)
    log.on_clock(15.0)
    log.on_mode("PLAYING", 15.0)
    log.on_clock(16.5)
    log.close(16.5)
    assert log.time_in == {"RESTING": 3.0, "PLAYING": 1.5}
    assert log.visits == {"RESTING": 1, "PLAYING": 1}


def test_modes_switched_before_any_clock_take_no_time():
    log = ModeLog()
    log.on_mode("RESTING", None)
    log.on_mode("PLAYING", None)
    log.close(None)
    assert sum(log.time_in.values()) == 0.0 and log.visits["RESTING"] == 1
    log.on_clock(2.0)
    log.close(5.0)
    assert log.time_in["PLAYING"] == 3.0 and log.time_in["RESTING"] == 0.0
