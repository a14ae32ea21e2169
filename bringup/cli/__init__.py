"""The ``petcat`` command line (docs/cli.md): start the cat and look into its graph without the
ROS 2 CLI.

    petcat run [run_all.py options]      # the same as python bringup/run_all.py
    petcat topics                        # names, types, publishers and measured rates
    petcat echo /petcat/mode             # print messages (contract QoS: latched at once)
    petcat hz /joint_states              # a topic's rate
    petcat pub /petcat/skill 'data: 1' --once
    petcat param list skill_executor     # parameters through the standard services
    petcat teleop                        # keyboard -> /cmd_vel (with petcat run --no-brain)

Every command talks on ROS_DOMAIN_ID 42 with local discovery (run_all.py's defaults) unless
you set ROS_DOMAIN_ID / ROS_AUTOMATIC_DISCOVERY_RANGE, over the loopback transport
(petcat_runtime.transport). Bad input or no graph: a one-line error, exit status 1.
"""

from __future__ import annotations

import argparse
import sys

from bringup.cli.graph import CliError
from bringup.cli.messages import canonical_type, looks_like_type
from petcat_msgs_py import topics


def _positive(text: str) -> float:
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text}: must be > 0")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text}: must be >= 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="petcat", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    contract = ", ".join(t.name for t in topics.CONTRACT)

    sub.add_parser("run", help="start the cat: sim, skill executor and brain "
                   "(bringup/run_all.py; `petcat run --help` lists its options)",
                   add_help=False)

    t = sub.add_parser("topics", help="list the graph's topics with types and measured rates")
    t.add_argument("--window", type=_positive, default=2.0,
                   help="seconds over which the rates are measured (default 2)")
    t.add_argument("--discovery", type=_positive, default=5.0,
                   help="seconds to wait for a graph to show up (default 5)")

    e = sub.add_parser("echo", help="print the messages of a topic (like ros2 topic echo)")
    e.add_argument("topic", help=f"a contract topic ({contract}) or any topic on the graph")
    e.add_argument("--count", type=int, default=0, help="exit after this many messages")
    e.add_argument("--once", action="store_true", help="same as --count 1")
    e.add_argument("--timeout", type=_non_negative, default=0.0,
                   help="exit with status 1 if nothing arrives within this many seconds")

    h = sub.add_parser("hz", help="measure a topic's rate (like ros2 topic hz)")
    h.add_argument("topic")
    h.add_argument("--duration", type=_non_negative, default=0.0,
                   help="stop after this many seconds and print the average (0 = Ctrl-C)")
    h.add_argument("--interval", type=_non_negative, default=1.0,
                   help="seconds between rate lines (0 = only the final average)")
    h.add_argument("--timeout", type=_positive, default=10.0,
                   help="exit with status 1 if nothing arrives within this many seconds")

    u = sub.add_parser("pub", help="publish a message given as YAML (like ros2 topic pub)",
                       description="petcat pub TOPIC [TYPE] YAML: TYPE may be left out for a "
                       f"contract topic ({contract}).")
    u.add_argument("topic")
    u.add_argument("type_or_yaml", metavar="TYPE",
                   help="message type (e.g. std_msgs/String); optional for contract topics")
    u.add_argument("yaml", nargs="?", default=None, metavar="YAML",
                   help="the message as a YAML mapping, e.g. 'linear: {x: 0.3}'")
    u.add_argument("--once", action="store_true", help="publish one message and exit")
    u.add_argument("--times", type=int, default=0, help="publish this many and exit")
    u.add_argument("--rate", type=_positive, default=1.0, help="messages per second (1)")
    u.add_argument("--duration", type=_non_negative, default=0.0,
                   help="stop after this many seconds (0 = Ctrl-C)")
    u.add_argument("--wait", type=_non_negative, default=5.0,
                   help="seconds to wait for the subscribers before the first message (5)")
    u.add_argument("-w", "--subscribers", type=int, default=1, metavar="N",
                   help="wait for N matching subscriptions (like ros2 topic pub -w; 1)")

    a = sub.add_parser("param", help="list, get or set a node's parameters (like ros2 param)",
                       description="petcat param list NODE | get NODE NAME | set NODE NAME "
                       "VALUE; run_all.py starts the nodes petcat_sim, skill_executor, brain")
    a.add_argument("action", choices=("list", "get", "set"))
    a.add_argument("node", help="petcat_sim, skill_executor, brain, or any node")
    a.add_argument("name", nargs="?", help="parameter name (get, set)")
    a.add_argument("value", nargs="?", help="new value as YAML: true, 3, 0.5, PLAYING (set)")
    a.add_argument("--timeout", type=_positive, default=10.0,
                   help="seconds to wait for the node and each reply (10)")

    k = sub.add_parser("teleop", help="drive the cat from the keyboard (/cmd_vel); use with "
                       "petcat run --no-brain",
                       description="Keyboard -> /cmd_vel. From a terminal: keys in raw mode. "
                       "With --vx/--vy/--wz: one fixed command (no keys). From a pipe: each "
                       "character is a key, one per --key-interval s.")
    k.add_argument("--vx", type=float, default=None, help="fixed forward speed (m/s)")
    k.add_argument("--vy", type=float, default=None, help="fixed sideways speed (m/s)")
    k.add_argument("--wz", type=float, default=None, help="fixed turn rate (rad/s)")
    k.add_argument("--duration", type=_non_negative, default=0.0,
                   help="stop after this many seconds (0 = until quit or Ctrl-C)")
    k.add_argument("--rate", type=_positive, default=10.0, help="Twist messages per second")
    k.add_argument("--linear-step", type=_positive, default=0.1,
                   help="m/s per key press (0.1)")
    k.add_argument("--angular-step", type=_positive, default=0.3,
                   help="rad/s per key press (0.3)")
    k.add_argument("--key-interval", type=_non_negative, default=0.5,
                   help="keys from a pipe: seconds between two keys (0.5)")
    k.add_argument("--no-skill", action="store_true",
                   help="only /cmd_vel: do not request walk (and stay at the end)")
    k.add_argument("--wait", type=_positive, default=10.0,
                   help="seconds to wait for the skill executor to listen (10)")
    return p


def _run(argv: list[str]) -> int:
    from bringup import run_all

    sys.argv[0] = "petcat run"  # run_all's usage line
    return run_all.main(argv)


def dispatch(args: argparse.Namespace, p: argparse.ArgumentParser) -> int:
    if args.command == "topics":
        from bringup.cli.topic_cmds import topics_command

        return topics_command(args.window, args.discovery)
    if args.command == "echo":
        from bringup.cli.topic_cmds import echo_command

        return echo_command(args.topic, 1 if args.once else args.count, args.timeout)
    if args.command == "hz":
        from bringup.cli.topic_cmds import hz_command

        return hz_command(args.topic, args.duration, args.interval, args.timeout)
    if args.command == "pub":
        from bringup.cli.topic_cmds import pub_command

        type_name, text = args.type_or_yaml, args.yaml
        if text is None and looks_like_type(type_name):  # petcat pub /foo std_msgs/Empty
            text = ""
        elif text is None:  # petcat pub /cmd_vel 'linear: {x: 0.3}'
            type_name, text = None, args.type_or_yaml
            name = args.topic if args.topic.startswith("/") else "/" + args.topic
            if name not in topics.BY_NAME:
                p.error(f"pub {args.topic}: not a contract topic, so give its type: "
                        f"petcat pub {args.topic} TYPE YAML")
        else:
            try:
                canonical_type(type_name)
            except ValueError as exc:
                p.error(f"pub: {exc}")
        return pub_command(args.topic, type_name, text, once=args.once, rate=args.rate,
                           times=args.times, duration=args.duration, wait=args.wait,
                           subscribers=args.subscribers)
    if args.command == "param":
        from bringup.cli.param_cmd import param_command

        if args.action in ("get", "set") and args.name is None:
            p.error(f"param {args.action}: give the parameter name (petcat param list "
                    f"{args.node} lists them)")
        if args.action == "set" and args.value is None:
            p.error("param set: give the new value")
        if args.action != "set" and args.value is not None:
            p.error(f"param {args.action}: unexpected value {args.value!r}")
        if args.action == "list" and args.name is not None:
            p.error(f"param list: unexpected argument {args.name!r}")
        return param_command(args.action, args.node, args.name, args.value, args.timeout)
    if args.command == "teleop":
        from bringup.cli.teleop import check_fixed, teleop_command

        fixed = None
        if any(v is not None for v in (args.vx, args.vy, args.wz)):
            fixed = check_fixed(args.vx or 0.0, args.vy or 0.0, args.wz or 0.0)
        return teleop_command(fixed=fixed, duration=args.duration, rate=args.rate,
                              linear_step=args.linear_step, angular_step=args.angular_step,
                              key_interval=args.key_interval, request_skill=not args.no_skill,
                              wait=args.wait)
    raise AssertionError(args.command)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "run":  # every option belongs to run_all.py
        return _run(argv[1:])
    p = build_parser()
    args = p.parse_args(argv)
    try:
        return dispatch(args, p)
    except CliError as exc:
        print(f"petcat {args.command}: error: {exc}", file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        return 130
