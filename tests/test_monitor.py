"""run_all's live monitor: simulated time and time per mode, whatever else is on /clock."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from bringup.monitor import ModeLog, SimClock  # noqa: E402


def feed(clock: SimClock, log: ModeLog, stamps: list[float]) -> None:
    for t in stamps:
        log.on_progress(clock.advance(t))


def steps(start: float, stop: float, dt: float = 0.02) -> list[float]:
    n = int(round((stop - start) / dt))
    return [round(start + i * dt, 6) for i in range(n + 1)]


def test_a_mode_latched_before_the_first_clock_counts_from_the_first_clock():
    clock, log = SimClock(), ModeLog()
    log.on_mode("RESTING")  # the brain latches its mode before the sim's first /clock
    feed(clock, log, steps(12.0, 15.0))
    log.on_mode("PLAYING")
    feed(clock, log, steps(15.02, 16.5))
    assert log.time_in == pytest.approx({"RESTING": 3.0, "PLAYING": 1.5})
    assert log.visits == {"RESTING": 1, "PLAYING": 1}
    assert clock.simulated == pytest.approx(16.5)  # the clock starts at 0, heard late or not


def test_modes_switched_before_any_clock_take_no_time():
    clock, log = SimClock(), ModeLog()
    log.on_mode("RESTING")
    log.on_mode("PLAYING")
    assert sum(log.time_in.values()) == 0.0 and log.visits["RESTING"] == 1
    feed(clock, log, steps(2.0, 5.0))
    assert log.time_in["PLAYING"] == pytest.approx(3.0) and log.time_in["RESTING"] == 0.0


def test_a_held_sim_repeating_its_stamp_moves_nothing():
    clock, log = SimClock(), ModeLog()
    log.on_mode("OBSERVING")
    feed(clock, log, [0.0] * 50 + steps(0.0, 2.0))
    assert clock.simulated == pytest.approx(2.0) and clock.ignored == 0
    assert log.time_in["OBSERVING"] == pytest.approx(2.0)


def test_stray_old_stamps_from_another_publisher_are_ignored():
    """Another node on /clock (a second sim held at 0, a replay, `ros2 topic pub /clock`)
    interleaves old stamps with the sim's: they neither move the clock back nor add time
    to the mode of the moment (the summary once said 17 s of a 90 s run, a mode 0 s)."""
    clock, log = SimClock(), ModeLog()
    log.on_mode("EXPLORING")
    stamps = steps(0.0, 10.0)
    mixed = []
    for i, t in enumerate(stamps):
        mixed.append(t)
        if i % 25 == 0 and t > 1.0:
            mixed += [0.0, 0.0]  # e.g. a held lockstep sim of another graph
        if i % 40 == 0 and t > 1.0:
            mixed.append(t - 0.5)  # an out-of-order, older message
    for t in mixed[: len(mixed) // 2]:
        log.on_progress(clock.advance(t))
    log.on_mode("PLAYING")  # e.g. ros2 param set /brain forced_mode PLAYING
    for t in mixed[len(mixed) // 2:]:
        log.on_progress(clock.advance(t))
    assert clock.now == pytest.approx(10.0) and clock.simulated == pytest.approx(10.0)
    assert clock.resets == 0 and clock.ignored > 0
    assert sum(log.time_in.values()) == pytest.approx(10.0)
    assert log.time_in["EXPLORING"] > 4.0 and log.time_in["PLAYING"] > 4.0


def test_a_sim_reset_or_respawn_starts_a_new_stretch_that_adds_on():
    clock, log = SimClock(), ModeLog()
    log.on_mode("RESTING")
    feed(clock, log, steps(0.0, 30.0))
    feed(clock, log, steps(0.0, 12.0))  # the sim respawned: its clock starts again
    assert clock.resets == 1 and clock.now == pytest.approx(12.0)
    assert clock.simulated == pytest.approx(42.0)
    assert log.time_in["RESTING"] == pytest.approx(42.0)
    assert clock.ignored == 0


def test_a_restart_needs_rising_stamps_to_count():
    clock = SimClock()
    for t in steps(0.0, 5.0):
        clock.advance(t)
    assert clock.advance(1.0) == 0.0 and clock.advance(1.02) == 0.0
    assert clock.pending == 2 and clock.now == 5.0  # not yet: two stamps could be strays
    assert clock.advance(5.02) == pytest.approx(0.02)  # the sim goes on: they were strays
    assert clock.ignored == 2 and clock.resets == 0 and clock.pending == 0


def test_a_stray_stamp_far_ahead_neither_ends_the_run_nor_adds_time():
    clock = SimClock()
    for t in steps(0.0, 5.0):
        clock.advance(t)
    assert clock.advance(500.0) == 0.0 and clock.now == 5.0
    for t in steps(5.02, 6.0):
        clock.advance(t)
    assert clock.simulated == pytest.approx(6.0) and clock.ignored == 1


def test_a_stretch_the_listener_missed_still_counts_once_the_clock_goes_on_from_it():
    clock = SimClock()
    for t in steps(0.0, 5.0) + steps(9.0, 10.0):  # 4 s unheard (a starved listener)
        clock.advance(t)
    assert clock.simulated == pytest.approx(10.0) and clock.resets == 0
