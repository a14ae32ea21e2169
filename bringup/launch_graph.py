"""What ``launch/petcat.launch.py`` starts, computed by run_all.py's own code, and the two
small processes that stand in for what run_all.py does itself while it supervises.

``ros2 launch petcat petcat.launch.py seed:=1 clock:=lockstep`` turns its launch arguments
into run_all.py's command line (``run_all_argv``), lets ``run_all.parse_args`` check it and
``run_all.node_specs`` build the nodes, and starts each node's console script with exactly
the ROS arguments run_all.py would pass (``graph_nodes``): one definition of the graph, so
the two ways in cannot drift apart.

The launch file asks for that plan through a console script, ``petcat_launch_plan``
(``plan_main``, JSON on stdout), rather than importing this module: ``ros2 launch`` runs
in the system's Python, which has rclpy but, in general, not MuJoCo, PyTorch and the rest
of what run_all.py imports; the console scripts run in the Python the package was built
with. Two things run_all.py does in its own loop become processes here:

* ``petcat_wait_brain_ready`` (``wait_brain_ready_main``): in lockstep with a brain the
  skill executor is held back until the brain's /diagnostics say its models have loaded
  (run_all.held_until_brain_ready; at most run_all.BRAIN_READY_WAIT s), so the sim stays at
  t = 0 meanwhile; the launch file starts the executor when this process exits.
* ``petcat_stop_after`` (``stop_after_main``): ``duration:=S`` ends the launch after S
  simulated seconds heard on /clock (wall time without a sim), with run_all.py's wall-clock
  cap, rather than the sim's own ``duration`` parameter, which in lockstep also counts the
  wall seconds the executor is held back.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field

from bringup import run_all

#: The launch arguments: name -> (default, description). Each maps onto a run_all.py flag.
LAUNCH_ARGUMENTS: dict[str, tuple[str, str]] = {
    "seed": ("0", "seed for the sim and the brain (run_all.py --seed)"),
    "personality": (run_all.DEFAULT, "the brain's personality: a bundled name or a YAML file "
                    "(--personality)"),
    "clock": ("realtime", "realtime (paced to the wall clock) or lockstep (--clock)"),
    "viewer": ("false", "open MuJoCo's viewer, needs a display (--viewer)"),
    "no_brain": ("false", "do not start the brain (--no-brain)"),
    "no_sim": ("false", "do not start the sim: a robot driver provides the robot topics "
               "(--no-sim)"),
    "config": ("", "ROS 2 params YAML for the nodes, checked before anything starts "
               "(--config; bringup/config/default.yaml lists every parameter)"),
    "realtime_priority": (str(run_all.DEFAULT_REALTIME_PRIORITY),
                          "SCHED_FIFO priority of the sim and the executor in realtime "
                          "mode, 0 = normal scheduling (--realtime-priority)"),
    "duration": ("0", "stop after this many simulated seconds, 0 = until Ctrl-C "
                 "(--duration)"),
}
BOOLEAN_ARGUMENTS = ("viewer", "no_brain", "no_sim")
#: The console script of each module run_all.py starts as ``python -m <module>``
#: (pyproject.toml [project.scripts]; colcon installs them into lib/petcat, where
#: ``ros2 run petcat`` and launch_ros look). A module run_all.py starts that is not listed
#: here still starts, as ``python3 -m <module>`` (tests/test_ros_package.py flags it).
EXECUTABLES = {"petcat_sim": "petcat_sim_node", "petcat_skills": "petcat_skills_node",
               "petcat_brain": "petcat_brain_node",
               "bringup.robot_state": "petcat_robot_state"}
WAIT_BRAIN_READY = "petcat_wait_brain_ready"
STOP_AFTER = "petcat_stop_after"
LAUNCH_PLAN = "petcat_launch_plan"
PACKAGE = "petcat"
#: What run_all.py sets in its children's environment unless already set.
ENVIRONMENT_DEFAULTS = {"ROS_DOMAIN_ID": run_all.DEFAULT_DOMAIN_ID,
                        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                        "PYTHONUNBUFFERED": "1"}


class LaunchArgumentError(ValueError):
    """A launch argument run_all.py would refuse (the message says which and why)."""


@dataclass
class GraphNode:
    """One node to start: ``ros2 run petcat <executable> --ros-args <ros_arguments>``."""

    name: str  # run_all.py's name for it: sim, skills, brain...
    module: str  # what run_all.py runs with python -m
    executable: str | None  # its console script; None: none, start python -m module
    ros_arguments: list[str]
    respawn: bool = True
    held_until_brain_ready: bool = False
    env: dict[str, str] = field(default_factory=dict)


def _boolean(name: str, value: str) -> bool:
    lowered = value.strip().lower()
    if lowered in ("true", "1", "yes", "on"):
        return True
    if lowered in ("false", "0", "no", "off", ""):
        return False
    raise LaunchArgumentError(f"{name}:={value!r}: use true or false")


def run_all_argv(values: Mapping[str, str]) -> list[str]:
    """run_all.py's command line for the launch arguments ``values`` (missing: defaults)."""
    unknown = sorted(set(values) - set(LAUNCH_ARGUMENTS))
    if unknown:
        raise LaunchArgumentError(f"unknown launch argument(s) {unknown}; the arguments "
                                  f"are: {', '.join(LAUNCH_ARGUMENTS)}")
    v = {name: values.get(name, default) for name, (default, _) in LAUNCH_ARGUMENTS.items()}
    argv = ["--seed", v["seed"], "--personality", v["personality"], "--clock", v["clock"],
            "--realtime-priority", v["realtime_priority"], "--duration", v["duration"]]
    for name in BOOLEAN_ARGUMENTS:
        if _boolean(name, v[name]):
            argv.append("--" + name.replace("_", "-"))
    if v["config"].strip():
        argv += ["--config", v["config"]]
    return argv


def parse(values: Mapping[str, str]) -> argparse.Namespace:
    """run_all.parse_args on the launch arguments; LaunchArgumentError where it refuses."""
    argv = run_all_argv(values)
    try:
        return run_all.parse_args(argv)
    except SystemExit as exc:  # argparse has printed the reason to stderr
        raise LaunchArgumentError(f"run_all.py {' '.join(argv)} was refused (exit "
                                  f"{exc.code}); see the message above") from None


def graph_nodes(values: Mapping[str, str]) -> list[GraphNode]:
    """The nodes run_all.py would start for the launch arguments ``values``, in its order,
    each with the ROS arguments run_all.node_specs gives it."""
    return nodes_for(parse(values))


def nodes_for(args: argparse.Namespace) -> list[GraphNode]:
    """``graph_nodes`` for run_all.py's parsed arguments."""
    held = run_all.held_until_brain_ready(args)
    nodes = []
    for spec in run_all.node_specs(args):
        # run_all's command: python -m <module> --ros-args <ros arguments>
        if spec.argv[1:2] != ["-m"] or spec.argv[3:4] != ["--ros-args"]:
            raise LaunchArgumentError(f"run_all.py starts {spec.name} as {spec.argv}, which "
                                      "the launch file cannot start (only python -m nodes)")
        module = spec.argv[2]
        nodes.append(GraphNode(spec.name, module, EXECUTABLES.get(module),
                               list(spec.argv[4:]), respawn=spec.respawn,
                               held_until_brain_ready=spec.name in held, env=dict(spec.env)))
    return nodes


def environment_defaults(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The variables run_all.py would set for its children that ``environ`` lacks."""
    env = os.environ if environ is None else environ
    return {k: v for k, v in ENVIRONMENT_DEFAULTS.items() if k not in env}


def plan(values: Mapping[str, str], environ: Mapping[str, str] | None = None) -> dict:
    """Everything the launch file needs for the launch arguments ``values``, as plain data:
    the nodes, the duration, whether a sim runs, the environment defaults, the models."""
    from petcat_runtime import manifest

    args = parse(values)
    return {
        "nodes": [asdict(n) for n in nodes_for(args)],
        "duration": float(args.duration),
        "no_sim": bool(args.no_sim),
        "environment": environment_defaults(environ),
        "models_dir": str(manifest.MODELS_DIR),
        "models_found": manifest.MODELS_DIR.is_dir(),
        "python": sys.executable,  # for a module without a console script: python -m
    }


def plan_main(argv: list[str] | None = None) -> int:
    """``petcat_launch_plan --describe``: the launch arguments (name: [default,
    description]) and the environment defaults, as JSON; ``petcat_launch_plan NAME:=VALUE
    ...``: ``plan`` as JSON. A refused argument: its reason on stderr, exit 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv == ["--describe"]:
        print(json.dumps({"arguments": LAUNCH_ARGUMENTS,
                          "environment": environment_defaults()}))
        return 0
    bad = [a for a in argv if ":=" not in a]
    if bad:
        print(f"{LAUNCH_PLAN}: expected NAME:=VALUE arguments, got {bad}", file=sys.stderr)
        return 2
    values = dict(a.split(":=", 1) for a in argv)
    try:
        # stdout carries the JSON only: run_all's notes (a params file that sets a flag's
        # parameter, a node package missing) go to stderr, which launch shows
        with contextlib.redirect_stdout(sys.stderr):
            result = plan(values)
    except LaunchArgumentError as exc:
        print(f"{LAUNCH_PLAN}: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


# --------------------------------------------------------------------------- helpers


def _spin_until(done: Callable[[], bool], timeout: float, node_name: str,
                subscribe: Callable[[object], object]) -> bool:
    """Spin a fresh node named ``node_name`` (its subscriptions made by ``subscribe(node)``)
    until ``done()`` or ``timeout`` wall seconds; True if done."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init(args=None)
    try:
        node = rclpy.create_node(node_name)
        subscribe(node)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        return done()
    except KeyboardInterrupt:
        return False
    finally:
        rclpy.try_shutdown()


def wait_brain_ready_main(argv: list[str] | None = None) -> int:
    """Exit once the brain reports its models loaded on /diagnostics, or after the timeout
    (then the executor starts anyway, as with run_all.py). Always 0: the launch file starts
    the skill executor when this process exits."""
    p = argparse.ArgumentParser(description=wait_brain_ready_main.__doc__)
    p.add_argument("--timeout", type=float, default=run_all.BRAIN_READY_WAIT)
    args, _ = p.parse_known_args(sys.argv[1:] if argv is None else argv)
    from diagnostic_msgs.msg import DiagnosticArray

    from bringup.monitor import brain_models_loaded
    from petcat_brain.params import BrainParams
    from petcat_msgs_py import topics
    from petcat_msgs_py.errors import ContractError
    from petcat_msgs_py.ros import qos
    from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array

    ready = {"yes": False}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        try:
            brain = parse_diagnostic_array(msg).get(BrainParams.node_name)
        except ContractError:
            return
        ready["yes"] = ready["yes"] or brain_models_loaded(brain)

    t0 = time.monotonic()
    ok = _spin_until(lambda: ready["yes"], args.timeout, "petcat_wait_brain_ready",
                     lambda node: node.create_subscription(
                         DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.DEFAULT))
    waited = time.monotonic() - t0
    if ok:
        print(f"[launch] brain models loaded after {waited:.1f} s: starting the skill "
              "executor", flush=True)
    else:
        print(f"[launch] the brain has not reported its models loaded after {waited:.0f} s "
              "(see its log): starting the skill executor anyway", flush=True)
    return 0


def stop_after_main(argv: list[str] | None = None) -> int:
    """Exit after ``--duration`` simulated seconds heard on /clock (wall seconds when no
    /clock comes), or at run_all.py's wall-clock cap (3 x duration + 60 s, exit 1)."""
    p = argparse.ArgumentParser(description=stop_after_main.__doc__)
    p.add_argument("--duration", type=float, required=True)
    p.add_argument("--no-clock", action="store_true", help="count wall time (no sim)")
    args, _ = p.parse_known_args(sys.argv[1:] if argv is None else argv)
    from rosgraph_msgs.msg import Clock

    from bringup.monitor import SimClock
    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import codec, qos

    clock = SimClock()
    t0 = time.monotonic()

    def elapsed() -> float:
        if args.no_clock:
            return time.monotonic() - t0
        return clock.simulated if clock.now is not None else 0.0

    def on_clock(msg: Clock) -> None:
        clock.advance(codec.stamp_from_msg(msg.clock))

    def subscribe(node) -> None:
        if not args.no_clock:
            node.create_subscription(Clock, topics.CLOCK, on_clock, qos.SENSOR)

    cap = args.duration * 3 + 60
    done = _spin_until(lambda: elapsed() >= args.duration, cap, "petcat_stop_after", subscribe)
    print(f"[launch] {'simulated' if not args.no_clock else 'wall'} time "
          f"{elapsed():.1f} s of {args.duration:g} s after {time.monotonic() - t0:.0f} s: "
          "stopping the graph", flush=True)
    return 0 if done else 1


if __name__ == "__main__":
    sys.exit(plan_main())
