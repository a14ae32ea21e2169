"""The whole cat under ``ros2 launch``: the graph ``python bringup/run_all.py`` starts.

    ros2 launch petcat petcat.launch.py
    ros2 launch petcat petcat.launch.py seed:=1 duration:=60
    ros2 launch petcat petcat.launch.py clock:=lockstep personality:=kitten
    ros2 launch petcat petcat.launch.py no_brain:=true     # drive it via /petcat/skill
    ros2 launch petcat petcat.launch.py --show-args        # every argument

The nodes, their parameters and their order come from run_all.py itself, through the
``petcat_launch_plan`` executable (``bringup.launch_graph``), so both ways in start the same
graph; see docs/ros2_workspace.md. This file imports nothing of the project: ``ros2 launch``
runs in the system's Python, the project's executables in the Python it was built with.
Like run_all.py: ROS_DOMAIN_ID 42 and local-only discovery unless you set those variables
yourself.
"""

from __future__ import annotations

import json
import os
import subprocess

from ament_index_python.packages import get_package_prefix
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.launch_description import LaunchDescription
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "petcat"
PLANNER = "petcat_launch_plan"
WAIT_BRAIN_READY = "petcat_wait_brain_ready"
STOP_AFTER = "petcat_stop_after"
#: Seconds between a node's exit and its restart (run_all.py's supervisor restarts at once;
#: a pause keeps a node that fails at start from spinning).
RESPAWN_DELAY = 1.0


def _ask_planner(arguments: list[str]) -> dict:
    """Run ``petcat_launch_plan`` (lib/petcat) with ``arguments``; its JSON answer."""
    planner = os.path.join(get_package_prefix(PACKAGE), "lib", PACKAGE, PLANNER)
    proc = subprocess.run([planner, *arguments], capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        raise RuntimeError(f"{PLANNER} {' '.join(arguments)} refused (exit {proc.returncode})"
                           f":\n{proc.stderr.strip()}")
    return json.loads(proc.stdout)


def _graph(context: object, names: list[str]) -> list[object]:
    """The nodes for the launch arguments ``names`` as given (resolved at launch time)."""
    plan = _ask_planner([f"{n}:={LaunchConfiguration(n).perform(context)}" for n in names])
    actions: list[object] = []
    if not plan["models_found"]:
        actions.append(LogInfo(msg=f"[petcat] no models at {plan['models_dir']}: build the "
                               "workspace with colcon build --symlink-install (the nodes "
                               "read models/ next to the source)"))
    waiter = None
    for n in plan["nodes"]:
        common = dict(output="screen", respawn=n["respawn"], respawn_delay=RESPAWN_DELAY,
                      additional_env=n["env"] or None)
        # (on shutdown launch waits 5 s from SIGINT to SIGTERM, run_all.py 1.5 s: on two
        # loaded cores the nodes' teardown took longer than 1.5 s in every node, measured)
        if n["executable"] is None:  # no console script (yet): python -m, as run_all.py
            node = ExecuteProcess(cmd=[plan["python"], "-m", n["module"], "--ros-args",
                                       *n["ros_arguments"]], name=n["name"], **common)
        else:
            node = Node(package=PACKAGE, executable=n["executable"],
                        ros_arguments=n["ros_arguments"], **common)
        if not n["held_until_brain_ready"]:
            actions.append(node)
            continue
        if waiter is None:
            waiter = Node(package=PACKAGE, executable=WAIT_BRAIN_READY, output="screen")
            actions.append(waiter)
        actions.append(RegisterEventHandler(OnProcessExit(target_action=waiter,
                                                          on_exit=[node])))
    if plan["duration"] > 0:
        no_clock = ["--no-clock"] if plan["no_sim"] else []  # no sim: wall time, as run_all
        stopper = Node(package=PACKAGE, executable=STOP_AFTER,
                       arguments=["--duration", str(plan["duration"]), *no_clock],
                       output="screen")
        actions += [stopper, RegisterEventHandler(OnProcessExit(
            target_action=stopper, on_exit=[EmitEvent(event=Shutdown(
                reason=f"duration {plan['duration']:g} s reached"))]))]
    return actions


def generate_launch_description() -> LaunchDescription:
    described = _ask_planner(["--describe"])
    arguments = described["arguments"]  # name -> [default, description]
    env = described["environment"]  # what run_all.py sets for its nodes, where unset
    domain = env.get("ROS_DOMAIN_ID") or os.environ.get("ROS_DOMAIN_ID", "0")
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, description) in arguments.items()),
        *(SetEnvironmentVariable(name, value) for name, value in env.items()),
        LogInfo(msg=f"[petcat] ROS_DOMAIN_ID={domain}; watch with: ROS_DOMAIN_ID={domain} "
                "ros2 topic echo /petcat/mode"),
        OpaqueFunction(function=_graph, kwargs={"names": list(arguments)}),
    ])
