#!/usr/bin/env python3
"""SIGKILL the skill executor, the brain and the sim of the running graph in turn and measure
how the cat degrades and recovers (issue 8, item 1).

    python scripts/fault_inject.py                      # 20 kills of each node, seed 0
    python scripts/fault_inject.py --kills 2 --seed 3 --out runs/faults/faults.json

The graph is bringup/run_all.py's (same node commands, same Supervisor), run realtime: a
lockstep sim only moves when commanded, so its command watchdog could never fire. For each
kill, after a seeded random wait (sim s) once the robot is back under brain control:

- executor killed: sim seconds from the kill until the sim's watchdog engages damping (the
  sim's /diagnostics ``watchdog_engaged_at``), limit 100 ms;
- every node: wall seconds until the supervisor has respawned it (limit 2 s; polled every
  few ms here, every 0.1 s by run_all.py), until the new process is heard from, and from the
  respawn until the robot stands under brain control again, getting up first if it fell
  (limit 10 s): upright, running the skill the brain decided after the respawn, at standing
  height when that skill is stay or walk;
- brain killed: the skills the executor runs while no brain decides, and the sim seconds it
  keeps walking (the executor drops walk for stay once decisions stop: 8 s after the last
  one at the goal, 24 s on the way to it);
- all along: every motor command on the wire is validated like the sim does (non-finite,
  out-of-range kp/kd/tau, bad layout) and the sim's own rejection counter is read from its
  /diagnostics; both must stay at zero.

Prints a Markdown table and writes everything (each kill's record) as JSON to ``--out``.
Runs on a private ROS_DOMAIN_ID (localhost discovery) unless you set one.
"""

from __future__ import annotations

import argparse
import collections
import os
import pathlib
import signal
import sys
import tempfile
import time
from collections.abc import Callable

REPO = pathlib.Path(__file__).resolve().parents[1]

from petcat_msgs_py.types import GET_UP_SKILL  # noqa: E402
from petcat_skills.executor import DECISION_TIMEOUT, WALK_TO_GOAL_FACTOR  # noqa: E402
from petcat_tools import faults  # noqa: E402

#: Wall seconds a kill may take to be recovered from before it is recorded as not recovered.
RECOVERY_CAP_WALL = 45.0
#: Wall seconds the graph gets to come up the first time (torch and SB3 imports on 2 cores).
STARTUP_CAP_WALL = 120.0
#: How often (wall s) the trunk posture is sampled.
POSTURE_PERIOD = 0.05


def private_environment() -> None:
    """What run_all.main sets, with a private domain id so parallel runs never meet."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])


class Observer:
    """An rclpy node that watches the graph: sim clock, trunk posture, every motor command,
    active skill, brain decisions and modes, and each node's /diagnostics."""

    def __init__(self, context: object) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.experimental import EventsExecutor
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray, String, UInt8

        from bringup.monitor import SimClock
        from petcat_msgs_py import topics
        from petcat_msgs_py.ros import qos

        self.node = rclpy.create_node("petcat_fault_observer", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.audit = faults.CommandAudit()
        self.sim_rejections = faults.SimRejections()
        #: /clock as bringup.monitor.SimClock hears it (a lone stray stamp moves nothing;
        #: a sim reset or respawn counts once its new stretch is confirmed)
        self.sim_clock = SimClock()
        self.clock: float | None = None
        self.clock_wall = -1.0
        self.commands = 0
        self.last_command_wall = -1.0
        self.last_command_sim: float | None = None
        self.active: str | None = None
        self.active_wall = -1.0
        self.active_log: list[tuple[float, float | None, str]] = []
        self.decisions: list[tuple[float, float | None, str]] = []
        self.modes: list[tuple[float, float | None, str]] = []
        self.diagnostics: dict[str, tuple[float, object]] = {}
        self.heard: dict[str, float] = collections.defaultdict(lambda: -1.0)
        #: (wall time, damping?) of the recent motor commands
        self.command_log: collections.deque[tuple[float, bool]] = collections.deque(
            maxlen=20000)
        self._odom_raw: bytes | None = None
        self._posture: tuple[float, float, float] | None = None
        self._posture_raw: bytes | None = None
        self._odom_type = Odometry
        n = self.node
        n.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.CLOCK, raw=True)
        n.create_subscription(Odometry, topics.ODOM, self._on_odom, qos.SENSOR, raw=True)
        n.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, self._on_command,
                              qos.COMMAND)
        n.create_subscription(String, topics.ACTIVE_SKILL, self._on_active, qos.LATCHED)
        n.create_subscription(UInt8, topics.SKILL, self._on_skill, qos.DECISION)
        n.create_subscription(String, topics.MODE, self._on_mode, qos.LATCHED)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                              qos.DEFAULT)

    @property
    def clock_resets(self) -> int:
        return self.sim_clock.resets

    # ------------------------------------------------------------------ callbacks
    def _on_clock(self, data: bytes) -> None:
        from petcat_skills.runner import peek_stamp_ns

        ns = peek_stamp_ns(data)
        if ns is None:
            return
        self.sim_clock.advance(ns * 1e-9)
        self.clock, self.clock_wall = self.sim_clock.now, time.monotonic()
        self.heard["sim"] = self.clock_wall

    def _on_odom(self, data: bytes) -> None:
        self._odom_raw = data

    def _on_command(self, msg: object) -> None:
        cmd = self.audit.check(msg)
        self.commands += 1
        self.last_command_wall = time.monotonic()
        if cmd is not None:
            self.command_log.append((self.last_command_wall, bool(not cmd.kp.any())))
        self.last_command_sim = self.clock
        self.heard["skills"] = self.last_command_wall

    def _on_active(self, msg: object) -> None:
        self.active, self.active_wall = msg.data, time.monotonic()
        self.active_log.append((self.active_wall, self.clock, msg.data))

    def _on_skill(self, msg: object) -> None:
        from petcat_msgs_py.types import SkillId

        try:
            name = SkillId.parse(msg.data).skill_name
        except Exception:  # noqa: BLE001 - a bad id is the executor's business, logged here
            name = f"bad:{msg.data}"
        self.decisions.append((time.monotonic(), self.clock, name))

    def _on_mode(self, msg: object) -> None:
        now = time.monotonic()
        self.modes.append((now, self.clock, msg.data))
        self.heard["brain"] = now

    def _on_diagnostics(self, msg: object) -> None:
        from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array

        now = time.monotonic()
        for name, report in parse_diagnostic_array(msg).items():
            self.diagnostics[name] = (now, report)
            if name.startswith("petcat_sim"):
                self.sim_rejections.update(report.values)
            elif name == "brain":
                self.heard["brain"] = now

    # ------------------------------------------------------------------ queries
    def spin_once(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def posture(self) -> tuple[float, float, float] | None:
        """(sim stamp, projected gravity z, trunk height) of the newest /odom."""
        from rclpy.serialization import deserialize_message

        raw = self._odom_raw
        if raw is not None and raw is not self._posture_raw:
            self._posture_raw = raw
            msg = deserialize_message(raw, self._odom_type)
            o = msg.pose.pose.orientation
            self._posture = (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                             faults.gravity_z((o.w, o.x, o.y, o.z)), msg.pose.pose.position.z)
        return self._posture

    def report(self, name: str, since: float = -1.0) -> object | None:
        """The newest /diagnostics status of ``name`` received after wall time ``since``."""
        entry = self.diagnostics.get(name)
        return entry[1] if entry is not None and entry[0] > since else None

    def sim_report(self, since: float = -1.0) -> object | None:
        return self.report("petcat_sim: sim", since)

    def decision_after(self, wall: float) -> str | None:
        """The newest brain decision received after wall time ``wall``."""
        if self.decisions and self.decisions[-1][0] > wall:
            return self.decisions[-1][2]
        return None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


class GraphRun:
    """The full graph under bringup.supervisor, plus an Observer, in this process."""

    def __init__(self, clock: str = "realtime", seed: int = 0, log_dir: str | None = None,
                 max_restarts: int = 5, log: Callable[[str], None] = print) -> None:
        private_environment()
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from bringup import run_all
        from bringup.supervisor import Supervisor

        self.clock_mode = clock
        self.log = log
        self.log_dir = log_dir or tempfile.mkdtemp(prefix="petcat_faults_")
        args = run_all.parse_args(["--clock", clock, "--seed", str(seed), "--quiet"])
        self.supervisor = Supervisor(run_all.node_specs(args), max_restarts=max_restarts,
                                     log_dir=self.log_dir, logger=log)
        self._held = run_all.held_until_brain_ready(args)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.observer = Observer(self.context)
        self.posture = faults.PostureLog()
        self._posture_at = -1.0
        self.started_wall: float | None = None

    def start(self) -> None:
        """Start the graph as run_all does (in lockstep the executor once the brain has
        loaded its models)."""
        from bringup.monitor import brain_models_loaded
        from bringup.run_all import BRAIN_READY_WAIT

        self.supervisor.start(skip=self._held)
        self.started_wall = time.monotonic()
        if self._held:
            if not self.spin(lambda: brain_models_loaded(self.observer.report("brain")),
                             BRAIN_READY_WAIT):
                self.log(f"[graph] the brain did not report its models loaded within "
                         f"{BRAIN_READY_WAIT:.0f} s; starting {', '.join(sorted(self._held))}")
            self.supervisor.start()

    def spin(self, until: Callable[[], bool], timeout: float) -> bool:
        """Serve the observer and the supervisor until ``until()`` or ``timeout`` wall s."""
        end = time.monotonic() + timeout
        while True:
            if until():
                return True
            if time.monotonic() > end:
                return False
            self.step()

    def step(self) -> None:
        self.observer.spin_once(0.005)
        self.supervisor.poll()
        now = time.monotonic()
        if now - self._posture_at >= POSTURE_PERIOD:
            self._posture_at = now
            p = self.observer.posture()
            if p is not None:
                self.posture.add(p[0], p[1])

    def spin_sim(self, seconds: float, wall_cap: float) -> bool:
        """Run for ``seconds`` of sim time (or ``wall_cap`` wall seconds)."""
        start = self.observer.clock or 0.0
        return self.spin(lambda: (self.observer.clock or 0.0) >= start + seconds
                         or (self.observer.clock or 0.0) < start - 0.5, wall_cap)

    def under_brain_control(self, decided_after: float = -1.0,
                            height_before: float | None = None) -> bool:
        """See faults.standing_under_brain_control; ``decided_after``: only a decision
        received after this wall time counts."""
        p = self.observer.posture()
        decided = self.observer.decision_after(decided_after)
        return p is not None and faults.standing_under_brain_control(
            self.observer.active, decided, p[1], p[2], height_before)

    def wait_until_up(self, timeout: float = STARTUP_CAP_WALL) -> float | None:
        """Wall seconds from start until the robot first stands under brain control."""
        assert self.started_wall is not None
        ok = self.spin(lambda: self.under_brain_control(self.started_wall), timeout)
        return time.monotonic() - self.started_wall if ok else None

    def close(self) -> dict[str, int | None]:
        import rclpy

        try:
            codes = self.supervisor.stop()
        finally:
            self.observer.close()
            rclpy.shutdown(context=self.context)
        return codes

    def tracebacks(self) -> dict[str, int]:
        """Python tracebacks in each node's log (a node that survived an exception it
        should have handled still printed one)."""
        out = {}
        for name in self.supervisor.children:
            path = pathlib.Path(self.log_dir) / f"{name}.log"
            text = path.read_text(errors="replace") if path.exists() else ""
            out[name] = text.count("Traceback (most recent call last)")
        return out

    def tail(self, name: str, chars: int = 1500) -> str:
        path = pathlib.Path(self.log_dir) / f"{name}.log"
        return path.read_text(errors="replace")[-chars:] if path.exists() else ""


# --------------------------------------------------------------------------- one kill


def record_damping(rec: faults.FaultRecord, report: object, killed_sim: float | None) -> None:
    """From the sim's first /diagnostics after its watchdog tripped: the sim's own sim time
    from the dead executor's last command to damping (the kill came after that command, so
    this bounds kill -> damping), and the kill -> damping seen from the observer's /clock
    (which lags the sim by a few ms, so it reads a little long)."""
    engaged = float(report.values["watchdog_engaged_at"])
    last = float(report.values["last_command_at"])
    if 0.0 <= last <= engaged:  # not yet overwritten by the respawned executor's commands
        rec.damping_sim = engaged - last
    if killed_sim is not None:
        rec.damping_after_kill_observed_sim = engaged - killed_sim


def inject(run: GraphRun, kill: faults.Kill, wait_cap_wall: float = 60.0) -> faults.FaultRecord:
    """Wait ``kill.wait`` sim seconds, SIGKILL ``kill.node``, measure until recovered."""
    obs, sup = run.observer, run.supervisor
    run.spin_sim(kill.wait, wait_cap_wall)
    before = obs.sim_report()
    trips_before = int(before.values.get("watchdog_trips", "0")) if before else 0
    old_pid = sup.pid(kill.node)
    posture = obs.posture()
    rec = faults.FaultRecord(kill.index, kill.node, obs.clock, obs.active,
                             height_at_kill=None if posture is None else posture[2])
    killed_wall = time.monotonic()
    killed_sim = obs.clock
    os.killpg(old_pid, signal.SIGKILL)
    respawned_at: float | None = None
    online_at: float | None = None
    last_sim = killed_sim
    cap = killed_wall + RECOVERY_CAP_WALL
    seen_active, seen_decisions = len(obs.active_log), len(obs.decisions)

    def timeline() -> list[str]:
        """What the executor ran and the brain decided since the kill (wall s after it)."""
        events = [(w, f"active {name}") for w, _, name in obs.active_log[seen_active:]]
        events += [(w, f"decided {name}") for w, _, name in obs.decisions[seen_decisions:]]
        return [f"{w - killed_wall:.2f} {what}" for w, what in sorted(events)]

    def online() -> bool:
        return respawned_at is not None and obs.heard[kill.node] > respawned_at

    while time.monotonic() < cap:
        run.step()
        now = time.monotonic()
        if respawned_at is None and sup.pid(kill.node) != old_pid:
            respawned_at = now
            rec.respawn_wall = now - killed_wall
        if online_at is None and online():
            online_at = now
            rec.online_wall = now - killed_wall
        if obs.active == GET_UP_SKILL and obs.active_wall > killed_wall:
            rec.got_up = True
        if kill.node == "skills" and rec.damping_sim is None:
            report = obs.sim_report(killed_wall)
            if report is not None and int(report.values["watchdog_trips"]) > trips_before:
                record_damping(rec, report, killed_sim)
        if kill.node == "brain" and obs.decision_after(online_at or now) is None:
            # No decision from a new brain yet: what does the executor do on its own?
            if obs.active and (not rec.skills_while_brain_down
                               or rec.skills_while_brain_down[-1] != obs.active):
                rec.skills_while_brain_down.append(obs.active)
            t = obs.clock
            if obs.active == "walk" and t is not None and last_sim is not None:
                rec.walked_after_brain_death_sim += max(0.0, t - last_sim)
            last_sim = t
        if (online_at is not None and rec.decision_after_online_wall is None
                and obs.decision_after(online_at) is not None):
            rec.decision_after_online_wall = now - online_at
        # A new brain, or the brain after the sim's clock went back to zero, must have
        # decided; after an executor kill the brain's last decision still stands.
        decided_after = -1.0 if kill.node == "skills" else online_at
        if online_at is not None and run.under_brain_control(decided_after,
                                                             rec.height_at_kill):
            rec.recovery_wall = now - respawned_at
            break
        # A kill in the middle of a recovery would restart the supervisor's count only;
        # make sure the other nodes are still there.
    else:
        rec.notes.append(f"not back under brain control within {RECOVERY_CAP_WALL:g} s: "
                         f"active {obs.active}, posture {obs.posture()}, last decision "
                         f"{obs.decisions[-1] if obs.decisions else None}")
    rec.timeline = timeline()
    if kill.node == "skills" and rec.damping_sim is None:
        # The sim's diagnostics are 1 Hz: give them a moment if recovery was quick.
        run.spin(lambda: (r := obs.sim_report(killed_wall)) is not None
                 and int(r.values["watchdog_trips"]) > trips_before, 3.0)
        report = obs.sim_report(killed_wall)
        if report is not None and int(report.values["watchdog_trips"]) > trips_before:
            record_damping(rec, report, killed_sim)
        else:
            rec.notes.append("the sim never reported a watchdog trip after the kill")
    return rec


# --------------------------------------------------------------------------- the run


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--kills", type=int, default=20, help="SIGKILLs of each node")
    p.add_argument("--seed", type=int, default=0, help="seed of the kill times, sim and brain")
    p.add_argument("--min-wait", type=float, default=2.0,
                   help="shortest sim seconds between recovery and the next kill")
    p.add_argument("--max-wait", type=float, default=8.0,
                   help="longest sim seconds between recovery and the next kill")
    p.add_argument("--nodes", default=",".join(faults.NODES),
                   help="comma-separated nodes to kill, in turn")
    p.add_argument("--out", type=pathlib.Path, default=REPO / "runs" / "faults" / "faults.json")
    p.add_argument("--log-dir", type=pathlib.Path, default=None,
                   help="node logs (default: a temporary folder, printed)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    args = p.parse_args(argv)
    nodes = tuple(n for n in args.nodes.split(",") if n)
    unknown = [n for n in nodes if n not in faults.NODES]
    if unknown:
        p.error(f"--nodes: unknown {unknown}; choose from {list(faults.NODES)}")
    args.nodes = nodes
    if args.kills < 1:
        p.error("--kills must be >= 1")
    if not 0 < args.min_wait <= args.max_wait:
        p.error("need 0 < --min-wait <= --max-wait")
    return args


def run_faults(args: argparse.Namespace, log: Callable[[str], None] = print
               ) -> dict[str, object]:
    plan = faults.kill_schedule(args.kills, args.seed, args.nodes,
                                (args.min_wait, args.max_wait))
    run = GraphRun("realtime", args.seed, str(args.log_dir) if args.log_dir else None,
                   max_restarts=args.kills + 2, log=log)
    log(f"[faults] {len(plan)} kills ({args.kills} x {', '.join(args.nodes)}), seed "
        f"{args.seed}, realtime clock; node logs in {run.log_dir}")
    records: list[faults.FaultRecord] = []
    started = time.monotonic()
    load_before = os.getloadavg()
    run.start()
    result: dict[str, object] = {}
    try:
        up = run.wait_until_up()
        if up is None:
            raise RuntimeError(f"the graph never stood under brain control within "
                               f"{STARTUP_CAP_WALL:g} s; logs in {run.log_dir}\n"
                               f"{run.tail('skills')}\n{run.tail('brain')}")
        log(f"[faults] graph up and under brain control after {up:.1f} s")
        bar = None
        if not args.no_progress:
            from tqdm import tqdm
            bar = tqdm(total=len(plan), desc="kills", unit="kill")
        for kill in plan:
            rec = inject(run, kill)
            records.append(rec)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(node=kill.node, rec=f"{rec.recovery_wall or -1:.1f}s")
            if rec.recovery_wall is None:
                log(f"[faults] kill {kill.index} ({kill.node}) did not recover: {rec.notes}")
                # Give the graph a chance before the next kill rather than piling up faults.
                run.wait_until_up(RECOVERY_CAP_WALL)
        if bar is not None:
            bar.close()
    finally:
        alive = {name: run.supervisor.alive(name) for name in run.supervisor.children}
        restarts = len(run.supervisor.restart_events)
        codes = run.close()
    wall = time.monotonic() - started
    obs = run.observer
    rows = faults.summarise_faults(records, obs.audit, obs.sim_rejections.total,
                                   BRAIN_WALK_LIMIT_SIM)
    result = {
        "command": " ".join(["python", "scripts/fault_inject.py", *sys.argv[1:]]),
        "clock_mode": "realtime",
        "seed": args.seed,
        "kills_per_node": args.kills,
        "wall_s": wall,
        "load_avg_before": load_before,
        "load_avg_after": os.getloadavg(),
        "cpu_count": os.cpu_count(),
        "graph_up_after_wall_s": up,
        "restarts": restarts,
        "alive_before_stop": alive,
        "exit_codes": codes,
        "commands_audited": obs.audit.good + obs.audit.bad_total,
        "bad_commands": dict(obs.audit.bad),
        "first_bad_command": obs.audit.first_bad,
        "max_abs_tau_ff": obs.audit.max_abs_tau,
        "sim_rejected_total": obs.sim_rejections.total,
        "sim_incarnations_seen": obs.sim_rejections.incarnations,
        "clock_resets_seen": obs.clock_resets,
        "tracebacks_in_logs": run.tracebacks(),
        "rows": rows,
        "records": records,
        "log_dir": run.log_dir,
    }
    return result


#: Sim seconds the executor may keep walking after the brain died: its decision timeout for
#: a walk still on its way to the goal (counted from the last decision, which came before
#: the kill) plus a control period.
BRAIN_WALK_LIMIT_SIM = WALK_TO_GOAL_FACTOR * DECISION_TIMEOUT + 0.02

TABLE_COLUMNS = ("figure", "node", "n", "missing", "median", "p95", "max", "limit", "unit",
                 "pass")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    result = run_faults(args)
    print()
    print(faults.format_table(result["rows"], TABLE_COLUMNS))
    print(f"\n{result['commands_audited']} motor commands audited, bad: "
          f"{result['bad_commands'] or 0}; sim rejections: {result['sim_rejected_total']}; "
          f"clock mode realtime; {result['wall_s']:.0f} s wall; load average "
          f"{result['load_avg_before'][0]:.2f} before, {result['load_avg_after'][0]:.2f} "
          f"after ({result['cpu_count']} CPUs)")
    for rec in result["records"]:
        for note in rec.notes:
            print(f"  kill {rec.index} ({rec.node}): {note}")
    faults.write_json(args.out, result)
    print(f"JSON: {args.out}")
    return 0 if all(r["pass"] for r in result["rows"]) else 1


if __name__ == "__main__":
    sys.exit(main())
