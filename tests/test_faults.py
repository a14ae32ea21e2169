"""Faults, stale and late data, and a mini soak on the full graph (issue 8, items 1, 3, 4).

The long versions are scripts (scripts/fault_inject.py: 20 kills of each node;
scripts/soak.py: an hour of sim time); these are their short CI runs, plus unit tests of
the measurement core (petcat_tools/faults.py). The executor-alone stale-state behaviour (50 Hz,
damping and ERROR on a paused sim, recovery) is tested in tests/test_skills_node.py; here it
is the whole graph, with the time to damping measured.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from helpers import call_resending
from test_executor_core import FakePolicy, standing_loop

from petcat_msgs_py import robot  # noqa: E402
from petcat_msgs_py.diagnostics import Level  # noqa: E402
from petcat_msgs_py.ros import codec  # noqa: E402
from petcat_msgs_py.types import MotorCommand, SkillId  # noqa: E402
from petcat_sim.physics import PhysicsCore  # noqa: E402
from petcat_skills.executor import (  # noqa: E402
    DECISION_TIMEOUT,
    WALK_TO_GOAL_FACTOR,
    WIND_DOWN_STILL_TICKS,
    SkillExecutorCore,
    is_folded,
)
from petcat_skills.params import ExecutorConfig  # noqa: E402
from petcat_tools import (
    fault_inject,
    faults,  # noqa: E402
    soak,
)

# --------------------------------------------------------------------------- the core


def test_kill_schedule_is_seeded_in_turn_and_within_the_wait_range():
    plan = faults.kill_schedule(3, seed=7, wait_range=(1.0, 2.0))
    assert [k.node for k in plan] == list(faults.NODES) * 3
    assert [k.index for k in plan] == list(range(9))
    assert all(1.0 <= k.wait <= 2.0 for k in plan)
    assert plan == faults.kill_schedule(3, seed=7, wait_range=(1.0, 2.0))
    assert plan != faults.kill_schedule(3, seed=8, wait_range=(1.0, 2.0))


def test_command_audit_passes_contract_commands_and_counts_bad_ones():
    audit = faults.CommandAudit()
    good = codec.encode_motor_command(MotorCommand.create(robot.HOME_POSE, kp=35.0, kd=1.0))
    assert audit.check(good) is not None
    for value, index in ((float("nan"), 0), (1e6, 2), (-1.0, 3)):  # q, kp, kd columns
        bad = codec.encode_motor_command(MotorCommand.damping(robot.HOME_POSE))
        data = list(bad.data)
        data[index] = value
        bad.data = data
        assert audit.check(bad) is None
    assert audit.good == 1 and audit.bad_total == 3 and audit.first_bad


def test_sim_rejections_are_summed_over_sim_restarts():
    sr = faults.SimRejections()
    sr.update({"commands_accepted": "100", "rejected_total": "2"})
    sr.update({"commands_accepted": "200", "rejected_total": "3"})
    sr.update({"commands_accepted": "5", "rejected_total": "1"})  # a new sim process
    assert sr.total == 4 and sr.incarnations == 2


def test_posture_log_weights_sim_time_and_measures_fallen_stretches():
    log = faults.PostureLog(max_gap=1.0)
    t = 0.0
    for gz in [-1.0] * 10 + [-0.2] * 30 + [-0.7] * 5 + [-1.0] * 55:  # 0.1 s apart
        log.add(t, gz)
        t += 0.1
    log.add(0.0, -1.0)  # a restarted sim: its clock is back at zero, nothing is counted
    assert log.total_time == pytest.approx(9.9)
    assert log.upright_fraction == pytest.approx((1.0 + 5.4) / 9.9)
    assert log.falls == 1 and log.stretches == [pytest.approx(3.5)]
    log.add(0.1, -0.1)
    log.add(0.3, -0.1)
    assert log.fallen_now and log.longest_fallen == pytest.approx(3.5)


def test_rss_growth_is_measured_after_the_warm_up():
    s = faults.RssSeries("brain", 1, [(t, 100_000 + (50_000 if t < 60 else 0) + t)
                                      for t in range(0, 600, 10)])
    growth = s.growth(warmup=60.0)
    assert growth["growth"] == pytest.approx(0.0049, abs=1e-3)  # 100.1 -> 100.6 MB
    assert np.isnan(faults.RssSeries("x", 1, [(0.0, 1)]).growth(60.0)["growth"])
    assert faults.parse_rss_kb("Name:\tpython\nVmRSS:\t  12345 kB\n") == 12345


def test_standing_under_brain_control():
    ok = faults.standing_under_brain_control
    assert ok("stay", "stay", -1.0, 0.27)
    assert ok("walk", "hold", -1.0, 0.27)  # HOLD keeps whatever runs
    assert not ok("stay", "walk", -1.0, 0.27)  # not (yet) what the brain asked
    assert not ok("get_up", "stay", -1.0, 0.27) and not ok("damping", "stay", -1.0, 0.27)
    assert not ok("stay", "stay", -0.8, 0.27)  # tilted
    assert not ok("stay", "stay", -1.0, 0.06)  # collapsed in stay
    assert ok("stay", "stay", -1.0, 0.06, height_before=0.06)  # it was lying before
    assert not ok("stay", "stay", -1.0, 0.06, height_before=0.16)  # it was crouching
    assert ok("lie_belly", "lie_belly", -1.0, 0.06)


# --------------------------------------------------------------------------- executor core


@pytest.fixture(scope="module")
def physics() -> PhysicsCore:
    return PhysicsCore(scene="flat")


def _walking_loop(physics, tmp_path, goal_offset):
    (tmp_path / "MANIFEST.json").write_text('{"models": {}}\n')
    loop = standing_loop(physics, models_dir=tmp_path,
                         policy_loader=lambda name: FakePolicy(action=0.0))  # stands still
    loop.ex.set_goal(loop.state.base.position[:2] + np.asarray(goal_offset))
    loop.ex.request_skill(SkillId.WALK)
    return loop


def _ticks(seconds: float) -> int:
    return int(round(seconds / robot.CONTROL_DT))


def test_walk_gives_way_to_stay_once_requests_stop(physics, tmp_path):
    loop = _walking_loop(physics, tmp_path, (0.0, 0.0))  # already at the goal
    loop.run(_ticks(DECISION_TIMEOUT) - 2)
    assert loop.outputs[-1].active_skill == "walk"
    loop.run(4 + WIND_DOWN_STILL_TICKS)  # walk stops (joints still for a few ticks) first
    out = [o for o in loop.outputs[-4 - WIND_DOWN_STILL_TICKS:] if o.warnings]
    assert loop.outputs[-1].active_skill == "stay" and loop.ex.stats.decision_timeouts == 1
    assert out and "is the brain running?" in out[0].warnings[0]
    loop.ex.request_skill(SkillId.WALK)  # the brain is back
    loop.run(3)
    assert loop.outputs[-1].active_skill == "walk"


def test_the_decision_timeout_is_a_parameter(physics, tmp_path):
    loop = _walking_loop(physics, tmp_path, (0.0, 0.0))
    loop.ex.decision_timeout = 2.0  # what the node's decision_timeout parameter sets
    loop.run(_ticks(2.0) + 2 + WIND_DOWN_STILL_TICKS)
    assert loop.outputs[-1].active_skill == "stay" and loop.ex.stats.decision_timeouts == 1


def test_walk_toward_a_goal_gets_longer_then_stops_too(physics, tmp_path):
    loop = _walking_loop(physics, tmp_path, (5.0, 0.0))  # never gets there
    loop.run(_ticks(DECISION_TIMEOUT) + 10)
    assert loop.outputs[-1].active_skill == "walk"
    loop.ex.set_cmd_vel([0.0, 0.0, 0.0], physics.time)  # an operator counts as a request
    loop.run(_ticks(WALK_TO_GOAL_FACTOR * DECISION_TIMEOUT) - 5)
    assert loop.outputs[-1].active_skill == "walk"
    loop.run(10 + WIND_DOWN_STILL_TICKS)
    assert loop.outputs[-1].active_skill == "stay"
    assert "short of its goal" in " ".join(w for o in loop.outputs for w in o.warnings)


def test_a_collapsed_robot_gets_up_when_asked_to_stay(physics, tmp_path):
    (tmp_path / "MANIFEST.json").write_text('{"models": {}}\n')
    loop = standing_loop(physics, models_dir=tmp_path)
    loop.run(10)
    state = physics.step_control(MotorCommand.damping(loop.state.joints.position))
    physics.step(_ticks(3.0) * robot.SUBSTEPS)  # the robot's watchdog: damping, it sinks
    loop.state = physics.state()
    assert is_folded(loop.state) and loop.state.base.position[2] < 0.1, state
    loop.ex = SkillExecutorCore(models_dir=tmp_path)  # a respawned executor
    loop.run(5)
    assert loop.outputs[-1].active_skill == "stay"  # stay holds what it finds...
    loop.ex.request_skill(SkillId.STAY)  # ...but a brain asking for stay wants it standing
    loop.tick()
    loop.run(400, until=lambda o, s: o.active_skill == "stay")
    skills = [o.active_skill for o in loop.outputs]
    assert "get_up" in skills and skills[-1] == "stay" and loop.ex.stats.collapse_get_ups == 1
    assert loop.state.base.position[2] > 0.2 and not is_folded(loop.state)
    # Lying down on request is not a collapse: stay after lie_belly keeps lying.
    loop.ex.request_skill(SkillId.LIE_BELLY)
    loop.run(200)
    assert is_folded(loop.state)
    loop.ex.request_skill(SkillId.STAY)
    loop.run(50)
    assert loop.outputs[-1].active_skill == "stay" and loop.ex.stats.collapse_get_ups == 1
    assert loop.state.base.position[2] < 0.1


# --------------------------------------------------------------------------- the graph


@pytest.fixture(scope="class")
def graph():
    run = fault_inject.GraphRun("realtime", seed=3, max_restarts=10)
    run.start()
    try:
        up = run.wait_until_up()
        assert up is not None, (f"the graph never stood under brain control\n"
                                f"{run.tail('skills')}\n{run.tail('brain')}")
        yield run
    finally:
        codes = run.close()
        assert all(c is not None for c in codes.values()), f"a node was left running: {codes}"


class TestRunningGraph:
    def test_a_kill_of_each_node_is_survived_and_recovered_from(self, graph):
        # One kill each keeps this file near 90 s on two cores; the script does 20 each.
        plan = faults.kill_schedule(1, seed=11, wait_range=(0.5, 1.5))
        records = [fault_inject.inject(graph, kill) for kill in plan]
        obs = graph.observer
        rows = faults.summarise_faults(records, obs.audit, obs.sim_rejections.total,
                                       fault_inject.BRAIN_WALK_LIMIT_SIM)
        table = faults.format_table(rows, fault_inject.TABLE_COLUMNS)
        notes = [(r.index, r.node, r.height_at_kill, r.notes, r.timeline) for r in records]
        context = f"{table}\n{notes}"
        # What must always hold: every killed node came back, spoke, and the robot stood
        # under brain control again (within the script's RECOVERY_CAP_WALL, else 'missing').
        # How fast, in wall seconds, is a target of scripts/fault_inject.py (20 kills per
        # node, README table), not of this test: on two shared cores it spreads (a brain
        # respawn took 11.5 s to stand once, 3-6 s usually).
        assert all(r["missing"] == 0 and r["n"] > 0 for r in rows), context
        # Limits on the sim's own clock are properties of the design, not of the machine:
        # the sim's watchdog damps 100 ms of sim time after the last command, and the
        # executor stops walking a set sim time after the brain's last decision.
        sim_clock_rows = [r for r in rows if r["unit"] == "s sim" or r["unit"] == "commands"]
        assert sim_clock_rows and all(r["pass"] for r in sim_clock_rows), context
        assert len(graph.supervisor.restart_events) == len(plan)
        assert obs.audit.bad_total == 0 and obs.sim_rejections.total == 0
        assert graph.tracebacks() == {"sim": 0, "skills": 0, "robot_state": 0, "brain": 0}

    def test_paused_sim_executor_damps_reports_error_and_recovers(self, graph):
        obs, sim = graph.observer, graph.supervisor.pid("sim")
        assert graph.spin(graph.under_brain_control, 30.0), "not under brain control"
        stale_timeout = ExecutorConfig().stale_timeout
        paused = time.monotonic()
        graph.supervisor.children["sim"].process.send_signal(signal.SIGSTOP)
        try:
            graph.spin(lambda: False, 2.5)  # /diagnostics is 1 Hz: long enough for one
            last_state = obs.clock_wall  # the last /clock before the pause
            damping = [t for t, d in obs.command_log if d and t > last_state]
            report = obs.report("skill_executor", since=paused + stale_timeout)
        finally:
            graph.supervisor.children["sim"].process.send_signal(signal.SIGCONT)
        assert graph.supervisor.pid("sim") == sim and graph.supervisor.alive("sim")
        assert damping, "no damping command while the sim was paused"
        delay = damping[0] - last_state
        # The executor's stale test fires on its 50 Hz steady-clock watchdog once the
        # state is stale_timeout old: allow one watchdog period and scheduling jitter.
        assert delay <= stale_timeout + 2 * robot.CONTROL_DT + 0.05, delay
        assert len(damping) >= 50, "damping must keep coming at the control rate"
        assert report is not None and report.level == Level.ERROR, report
        assert "no fresh robot state" in report.message
        resumed = time.monotonic()
        assert graph.spin(lambda: obs.active not in ("damping", None)
                          and any(not d for t, d in obs.command_log if t > resumed), 10.0), \
            f"no stiff command after the sim resumed (active {obs.active})"
        assert graph.spin(lambda: (r := obs.report("skill_executor", since=resumed + 1.0))
                          is not None and r.level == Level.OK, 5.0), \
            obs.report("skill_executor").message
        assert graph.spin(lambda: graph.under_brain_control(resumed), 15.0)

    def test_sim_reset_sends_the_clock_back_and_everyone_carries_on(self, graph):
        from std_srvs.srv import Trigger

        obs = graph.observer
        resets, t_before = obs.clock_resets, obs.clock
        client = obs.node.create_client(Trigger, "/petcat_sim/reset")
        try:
            assert graph.spin(client.service_is_ready, 10.0), "no /petcat_sim/reset service"
            # A second reset (after a dropped reply) only sends the clock back again.
            reply = call_resending(client, Trigger.Request(), graph.spin)
            assert reply.success, reply.message
        finally:
            obs.node.destroy_client(client)
        reset_at = time.monotonic()
        assert graph.spin(lambda: obs.clock_resets > resets, 5.0)
        assert obs.clock < t_before
        # Decisions go on on the new clock (the brain's timer re-arms on the jump), and the
        # executor keeps commanding without a stall.
        assert graph.spin(lambda: sum(t > reset_at for t, _, _ in obs.decisions) >= 2, 15.0), \
            f"the brain stopped deciding after the clock went back\n{graph.tail('brain')}"
        times = [t for t, _ in obs.command_log if t > reset_at - 1.0]
        assert max(np.diff(times)) < 0.5, "the executor stalled after the clock went back"
        assert graph.spin(lambda: graph.under_brain_control(reset_at), 15.0)
        brain = obs.report("brain")
        assert brain is not None and int(brain.values.get("decision_errors", "0")) == 0
        assert graph.tracebacks() == {"sim": 0, "skills": 0, "robot_state": 0, "brain": 0}
        assert not graph.supervisor.restart_events or all(
            code == -signal.SIGKILL for _, _, code in graph.supervisor.restart_events)


def test_mini_soak_lockstep(tmp_path):
    args = soak.parse_args(["--minutes", "1", "--warmup", "20", "--rss-period", "4",
                            "--seed", "2", "--out", str(tmp_path / "soak.json"),
                            "--no-progress"])
    result = soak.run_soak(args)
    rows = {r["figure"]: r for r in result["rows"]}
    table = faults.format_table(result["rows"], soak.TABLE_COLUMNS)
    for figure, row in rows.items():
        if figure.startswith("modes visited"):
            continue  # all six, twice each, takes more than a minute
        if figure.startswith("upright"):
            # 95 % is an hour's share: one fall and get-up (~3 s) is 5 % of one minute, and
            # the brain plays (and falls) more in some minutes than others (86 % seen once)
            assert row["value"] >= 0.75, f"{figure}\n{table}"
            continue
        assert row["pass"], f"{figure}\n{table}"
    assert rows["modes visited (entries each)"]["value"] >= 3, table
    assert result["clock_mode"] == "lockstep"
    assert result["bad_commands"] == {} and result["sim_rejected_total"] == 0
