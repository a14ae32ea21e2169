#!/usr/bin/env python3
"""Start the whole cat: sim, skill executor and brain as supervised processes.

    python bringup/run_all.py                      # realtime, runs until Ctrl-C
    python bringup/run_all.py --duration 60 --seed 1
    python bringup/run_all.py --no-brain           # drive it yourself via /petcat/skill, /cmd_vel
    python bringup/run_all.py --no-sim             # bring your own robot driver
    python bringup/run_all.py --web                # and watch it at http://127.0.0.1:8080/

Discovery is local only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on ROS_DOMAIN_ID 42 unless
you set those variables yourself. Prints a live status line once a second and a summary at
the end. Ctrl-C or SIGTERM stops every node within 3 s (SIGINT -> SIGTERM -> SIGKILL).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import pathlib
import signal
import socket
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup import node_config  # noqa: E402
from bringup.monitor import Monitor  # noqa: E402
from bringup.supervisor import NodeSpec, Supervisor  # noqa: E402
from petcat_brain.personality import (  # noqa: E402
    DEFAULT,
    PersonalityError,
    bundled,
    load_personality,
)
from petcat_runtime import transport  # noqa: E402
from petcat_runtime.params import ConfigError  # noqa: E402
from petcat_runtime.realtime import MAX_PRIORITY  # noqa: E402

DEFAULT_DOMAIN_ID = "42"
DEFAULT_WEB_PORT = 8080
DEFAULT_WEB_HOST = "127.0.0.1"
#: SCHED_FIFO priority of the sim and the executor in realtime mode: on 2 shared cores it
#: takes the executor's p99 period jitter from 6.9 to 1.7 ms (petcat_runtime.realtime).
DEFAULT_REALTIME_PRIORITY = 80
#: The robot-state node subscribes to /joint_states only where tf2_msgs exists (live /tf).
LIVE_TF = importlib.util.find_spec("tf2_msgs") is not None
NODE_PACKAGES = {"sim": "petcat_sim", "skills": "petcat_skills", "brain": "petcat_brain"}
#: Lockstep: wall seconds the skill executor (whose commands move sim time) is held back at
#: most while the brain loads its policy and skill models.
BRAIN_READY_WAIT = 60.0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--duration", type=float, default=0.0,
                   help="stop after this many simulated seconds (0 = until Ctrl-C)")
    p.add_argument("--seed", type=int, default=0, help="seed for the sim and the brain")
    p.add_argument("--personality", default=DEFAULT,
                   help=f"the brain's personality: {', '.join(bundled())} or a YAML file "
                        "(docs: petcat_brain/personality.py)")
    p.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                   help="realtime: paced to the wall clock; lockstep: as fast as the loop runs")
    p.add_argument("--viewer", action="store_true", help="open MuJoCo's viewer (needs a display)")
    p.add_argument("--no-brain", action="store_true", help="do not start the brain")
    p.add_argument("--no-sim", action="store_true",
                   help="do not start the sim: a real robot driver provides the robot topics")
    p.add_argument("--driver", default="",
                   help="with --no-sim: a command that starts your robot driver (supervised)")
    p.add_argument("--config", type=pathlib.Path, default=None,
                   help="ROS 2 params YAML for the nodes, checked before anything starts "
                   "(bringup/config/default.yaml lists every parameter with its default and "
                   "valid values); set clock_mode, seed, viewer and duration with the flags")
    p.add_argument("--log-dir", type=pathlib.Path, default=None,
                   help="write each node's output to LOG_DIR/<node>.log instead of the terminal")
    p.add_argument("--video", type=pathlib.Path, default=None,
                   help="film the run (offscreen, shadows off) into this MP4")
    p.add_argument("--record", type=pathlib.Path, default=None,
                   help="record every contract topic into this MCAP file")
    p.add_argument("--realtime-priority", type=int, default=DEFAULT_REALTIME_PRIORITY,
                   metavar="N",
                   help="SCHED_FIFO priority (1-98) of the sim and the skill executor with "
                   f"--clock realtime (default {DEFAULT_REALTIME_PRIORITY}; 0 = normal "
                   "scheduling; needs root or CAP_SYS_NICE, else they warn and run normally). "
                   "Lockstep runs at normal priority")
    p.add_argument("--web", action="store_true",
                   help="serve a live web view (3D cat, mode, skill, mood; docs/web_view.md) "
                   "at http://WEB_HOST:WEB_PORT/ (needs the 'web' extra: viser)")
    p.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, metavar="PORT",
                   help=f"port of the web view (default {DEFAULT_WEB_PORT})")
    p.add_argument("--web-host", default=DEFAULT_WEB_HOST, metavar="HOST",
                   help=f"address the web view binds (default {DEFAULT_WEB_HOST}: this "
                   "machine only; from elsewhere use ssh -L, see docs/web_view.md)")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    args = p.parse_args(argv)
    if args.duration < 0:
        p.error("--duration must be >= 0")
    if not 0 <= args.realtime_priority <= MAX_PRIORITY:
        p.error(f"--realtime-priority {args.realtime_priority}: must be 0 (normal scheduling) "
                f"to {MAX_PRIORITY}")
    if args.config is not None:
        if not args.config.is_file():
            p.error(f"--config {args.config}: no such file")
        check_config(p, args.config)
    try:
        load_personality(args.personality)
    except PersonalityError as exc:
        p.error(f"--personality: {exc}")
    if args.personality not in bundled():  # a file: the brain runs in another directory
        args.personality = str(pathlib.Path(args.personality).resolve())
    if args.web:
        check_web(p, args)
    return args


def check_web(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse a --web that cannot serve where the banner says: viser missing, or the port
    taken (viser would quietly move to the next free port)."""
    if importlib.util.find_spec("viser") is None:
        p.error("--web needs viser: pip install -e '.[web]'")
    if not 1 <= args.web_port <= 65535:
        p.error(f"--web-port {args.web_port}: must be 1-65535")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        # as viser's server binds: a port left in TIME_WAIT by a previous run is free
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((args.web_host, args.web_port))
        except OSError as exc:
            p.error(f"--web-port {args.web_port} on {args.web_host}: {exc.strerror}; pick "
                    "another port")


def check_config(p: argparse.ArgumentParser, path: pathlib.Path) -> None:
    """Validate the params file with the nodes' own parameter tables: a bad section, key or
    value exits 2 naming node.key before any node starts."""
    try:
        values = node_config.load(path)
    except ConfigError as exc:
        p.error(f"--config {path}: {exc}")
    if values.get("petcat_sim", {}).get("duration", 0.0) != 0.0:
        p.error(f"--config {path}: petcat_sim.duration: use run_all.py --duration (a sim that "
                "stops by itself would be restarted by the supervisor)")
    for (node, key), flag in node_config.RUN_ALL_FLAGS.items():
        if key in values.get(node, {}) and key != "duration":
            print(f"[run_all] note: {path} sets {node}.{key}, which run_all.py also sets from "
                  f"{flag}; the flag wins", flush=True)


def node_specs(args: argparse.Namespace) -> list[NodeSpec]:
    py = sys.executable
    # The params file comes first: in ROS 2 the last setting wins, so the flags below
    # (--clock, --seed, --viewer) override the file.
    params = ["--params-file", str(args.config.resolve())] if args.config else []
    # A real robot driver (--no-sim) runs on wall time and publishes no /clock.
    sim_time = ["-p", f"use_sim_time:={'false' if args.no_sim else 'true'}"]
    # Lockstep is a deterministic simulation, not a timing-critical loop: it stays normal.
    realtime = args.clock == "realtime" or args.no_sim
    priority = ["-p", f"realtime_priority:={args.realtime_priority if realtime else 0}"]
    specs = []
    if not args.no_sim:
        # Hold sim time until the skill executor and any recorder/camera have subscribed, so
        # they all see the run from its first state.
        listeners = 1 + bool(args.record) + bool(args.video) + LIVE_TF + bool(args.web)
        sim = ["-p", f"clock_mode:={args.clock}", "-p", f"seed:={args.seed}",
               "-p", f"wait_for_subscribers:={listeners}", *priority]
        if args.viewer:
            sim += ["-p", "viewer:=true"]
        specs.append(NodeSpec("sim", [py, "-m", "petcat_sim", "--ros-args", *params, *sim]))
    elif args.driver:
        specs.append(NodeSpec("driver", ["/bin/sh", "-c", args.driver]))
    specs.append(NodeSpec("skills", [py, "-m", "petcat_skills", "--ros-args", *params,
                                     *sim_time, *priority]))
    specs.append(NodeSpec("robot_state", [py, "-m", "bringup.robot_state", "--ros-args",
                                          *sim_time]))
    if not args.no_brain:
        specs.append(NodeSpec("brain", [py, "-m", "petcat_brain", "--ros-args", *params,
                                        *sim_time, "-p", f"seed:={args.seed}",
                                        "-p", f"personality:={args.personality}"]))
    missing = [s for s in specs if s.name in NODE_PACKAGES
               and importlib.util.find_spec(f"{NODE_PACKAGES[s.name]}.__main__") is None]
    for s in missing:
        print(f"[run_all] {NODE_PACKAGES[s.name]} has no node yet; not starting {s.name}")
    return [s for s in specs if s not in missing]


def held_until_brain_ready(args: argparse.Namespace) -> set[str]:
    """Nodes started only once the brain has loaded its models.

    A lockstep sim advances one control period per motor command, as fast as the executor
    sends them: started at once, the executor would run ~20 simulated seconds of ``stay``
    while the brain loads, and how many depends on the machine. Held back, the sim stays at
    t = 0 (republishing its state) and the brain decides from the first simulated second.
    A realtime sim is a robot's stand-in and runs at once, like hardware."""
    lockstep_with_brain = args.clock == "lockstep" and not args.no_sim and not args.no_brain
    return {"skills"} if lockstep_with_brain else set()


def observer_specs(args: argparse.Namespace) -> list[NodeSpec]:
    """Recorder and camera: started first, stopped last, never respawned."""
    py = sys.executable
    specs = []
    if args.record:
        # A robot driver (--no-sim) publishes no /clock: stamp the recording with wall time.
        clock = ["--wall-clock"] if args.no_sim else []
        specs.append(NodeSpec("record", [py, "-m", "bringup.record", "--output",
                                         str(args.record), *clock], respawn=False))
    if args.video:
        specs.append(NodeSpec("video", [py, "-m", "bringup.video", "--output",
                                        str(args.video)], respawn=False))
    return specs


def web_specs(args: argparse.Namespace) -> list[NodeSpec]:
    """The live web view (bringup/web_view.py): a view, so a crash restarts it."""
    if not args.web:
        return []
    return [NodeSpec("web", [sys.executable, "-m", "bringup.web_view", "--host", args.web_host,
                             "--port", str(args.web_port)])]


def web_url(args: argparse.Namespace) -> str:
    host = "127.0.0.1" if args.web_host in ("0.0.0.0", "::", "") else args.web_host
    return f"http://{host}:{args.web_port}/"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    os.environ.setdefault("ROS_DOMAIN_ID", DEFAULT_DOMAIN_ID)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])
    # Before the monitor joins DDS; every node started below inherits it.
    local = transport.use_loopback_transport()
    discovery = "LOCALHOST" if local else os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    print(f"[run_all] ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} discovery={discovery} "
          f"({transport.describe()}); watch with: "
          f"petcat echo /petcat/mode (or ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
          f"ROS_AUTOMATIC_DISCOVERY_RANGE={discovery} ros2 topic echo /petcat/mode)")
    if args.web:
        print(f"[run_all] web view: {web_url(args)} (from another machine: ssh -L "
              f"{args.web_port}:127.0.0.1:{args.web_port} THIS_HOST, then open "
              f"http://127.0.0.1:{args.web_port}/)", flush=True)

    stop_requested = {"signal": None}

    def on_signal(signum, _frame) -> None:
        stop_requested["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    log_dir = str(args.log_dir) if args.log_dir else None
    specs = node_specs(args)
    with_sim = any(spec.name == "sim" for spec in specs)
    supervisor = Supervisor(specs, log_dir=log_dir)
    # The camera may still be rendering queued frames when the run ends: give it time.
    observers = Supervisor(observer_specs(args), log_dir=log_dir, sigint_grace=600.0)
    # Its own supervisor, with the nodes' short stop graces (not the camera's 600 s).
    web = Supervisor(web_specs(args), log_dir=log_dir)
    monitor = Monitor(live=not args.quiet)
    started = time.monotonic()
    observers.start()
    web.start()
    held = held_until_brain_ready(args)
    supervisor.start(skip=held)
    # Without /clock (no sim) durations count wall time; with a sim, simulated time, with a
    # wall-clock safety cap so a stalled graph cannot run forever.
    wall_cap = args.duration * 3 + 60 if args.duration else None
    exit_code = 0
    try:
        while stop_requested["signal"] is None:
            monitor.spin_once(0.1)
            supervisor.poll()
            web.poll()
            monitor.tick(supervisor)
            waited = time.monotonic() - started
            if held and (monitor.brain_ready or waited > BRAIN_READY_WAIT):
                names = ", ".join(sorted(held))
                if monitor.brain_ready:
                    print(f"[run_all] brain models loaded after {waited:.1f} s: starting "
                          f"{names}", flush=True)
                else:
                    print(f"[run_all] the brain has not reported its models loaded after "
                          f"{BRAIN_READY_WAIT:.0f} s (see its log): starting {names} anyway",
                          flush=True)
                supervisor.start()
                held = set()
            # With a sim, a duration is simulated time even before the first /clock: a
            # lockstep sim holds t = 0 until the executor has loaded its policies.
            if monitor.sim_time is not None:
                elapsed = monitor.simulated
            else:
                elapsed = 0.0 if with_sim else time.monotonic() - started
            if args.duration and elapsed >= args.duration:
                break
            if wall_cap and time.monotonic() - started > wall_cap:
                print(f"[run_all] simulated time reached only {elapsed:.1f} s of "
                      f"{args.duration} s in {wall_cap:.0f} s of wall time; stopping")
                exit_code = 1
                break
    finally:
        t0 = time.monotonic()
        codes = supervisor.stop()
        print(f"[run_all] stopped {len(codes)} node(s) in {time.monotonic() - t0:.2f} s")
        web.stop()
        observers.stop()
        monitor.close()
    print(monitor.summary(time.monotonic() - started, supervisor))
    for path, what in ((args.video, "video"), (args.record, "recording")):
        if path:
            print(f"{what}: {path}" + ("" if path.exists() else " (not written: see its log)"))
    return exit_code


if __name__ == "__main__":
    sys.exit(main())
