#!/usr/bin/env python3
"""Roll the whole cat out (sim, skills, brain via bringup/run_all.py), record it, and write
the paper's Table 1 (per mode: visits, mean/std dwell, top skill dispatches), switches per
minute, median skill run-length, time upright, falls and get-up times, as Markdown + JSON,
and a mode/skill timeline PNG.

    python scripts/measure_rollout.py --duration 300                   # lockstep, seed 0
    python scripts/measure_rollout.py --duration 120 --seed 1 --out-dir runs/rollout
    python scripts/measure_rollout.py --from-mcap runs/rollout/rollout.mcap --duration 120

The window is ``--duration`` simulated seconds from the brain's first /petcat/mode (in
lockstep run_all holds the sim at t = 0 until the brain has loaded its models): run_all
runs until then and is stopped with SIGINT. Analysis:
``petcat_tools/rollout_report.py``. Runs on a private ROS_DOMAIN_ID unless you set one.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.child import stop_processes  # noqa: E402
from petcat_tools import measure, rollout_report  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--duration", type=float, default=300.0,
                   help="simulated seconds analysed, from the first /petcat/mode")
    p.add_argument("--seed", type=int, default=0, help="seed of the sim and the brain")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--personality", default="paper",
                   help="the brain's personality (run_all.py --personality)")
    p.add_argument("--out-dir", type=pathlib.Path, default=REPO / "runs" / "rollout")
    p.add_argument("--from-mcap", type=pathlib.Path, default=None,
                   help="analyse this recording instead of running the graph")
    p.add_argument("--wall-cap", type=float, default=0.0,
                   help="give up after this many wall seconds (0: 4 x duration + 120)")
    args = p.parse_args(argv)
    if args.duration <= 0:
        p.error("--duration must be > 0")
    return args


def run_graph(args: argparse.Namespace, mcap: pathlib.Path) -> dict[str, object]:
    """Run run_all.py with --record until ``duration`` sim seconds after the first mode."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import codec, qos

    domain = measure.use_private_ros_domain(20, 70)
    log_dir = args.out_dir / "logs"
    cmd = [sys.executable, str(REPO / "bringup" / "run_all.py"), "--seed", str(args.seed),
           "--clock", args.clock, "--record", str(mcap), "--quiet", "--log-dir", str(log_dir),
           "--personality", args.personality]
    print(f"[rollout] ROS_DOMAIN_ID={domain} $ {' '.join(cmd)}", flush=True)
    proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True)
    state: dict[str, float | None] = {"sim": None, "first_mode": None}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("petcat_rollout_watch", context=context)

    def on_clock(msg: Clock) -> None:
        state["sim"] = codec.stamp_from_msg(msg.clock)

    def on_mode(_msg: String) -> None:
        if state["first_mode"] is None:
            state["first_mode"] = state["sim"] if state["sim"] is not None else 0.0
            print(f"[rollout] first mode at sim t={state['first_mode']:.1f} s", flush=True)

    node.create_subscription(Clock, topics.CLOCK, on_clock, qos.SENSOR)
    node.create_subscription(String, topics.MODE, on_mode, qos.LATCHED)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    wall_cap = args.wall_cap or 4 * args.duration + 120
    started = time.monotonic()
    last_print = started
    try:
        while proc.poll() is None:
            executor.spin_once(timeout_sec=0.1)
            t0, now = state["first_mode"], state["sim"]
            if t0 is not None and now is not None and now >= t0 + args.duration + 0.5:
                break
            if time.monotonic() - started > wall_cap:
                print(f"[rollout] wall cap {wall_cap:.0f} s reached; stopping", flush=True)
                break
            if time.monotonic() - last_print > 10:
                last_print = time.monotonic()
                print(f"[rollout] sim t={now if now is not None else float('nan'):.1f} s",
                      flush=True)
    finally:
        wall = time.monotonic() - started
        # SIGINT: run_all stops its nodes and the recorder
        stop_processes([proc], grace=(30.0, 3.0, 3.0), whole_group=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return {"command": cmd, "wall_s": wall, "run_all_exit": proc.returncode,
            "first_mode_sim_s": state["first_mode"], "last_sim_s": state["sim"]}


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    run_info: dict[str, object] = {}
    if args.from_mcap:
        mcap = args.from_mcap
    else:
        mcap = args.out_dir / "rollout.mcap"
        mcap.unlink(missing_ok=True)
        run_info = run_graph(args, mcap)
    rec = rollout_report.load_recording(mcap)
    if rec.first_mode_time is None:
        print(f"[rollout] {mcap} has no /petcat/mode: the brain never published (see "
              f"{args.out_dir / 'logs'})", file=sys.stderr)
        return 1
    report = rollout_report.analyse(rec, start=rec.first_mode_time, duration=args.duration)
    if report["span_s"] < 0.95 * args.duration:
        print(f"[rollout] warning: only {report['span_s']:.1f} s of the requested "
              f"{args.duration:.0f} s were recorded", file=sys.stderr)
    markdown = (f"Rollout: `{' '.join(['python scripts/measure_rollout.py', *sys.argv[1:]])}`"
                f" (clock {args.clock}, seed {args.seed}, personality {args.personality}; sim "
                "seconds)\n\n"
                + rollout_report.table_markdown(report))
    png = args.out_dir / "rollout_timeline.png"
    rollout_report.plot_timeline(report, rec, png)
    if report["posture"].get("samples"):
        rollout_report.plot_budget(report, args.out_dir / "posture_budget.png")
    (args.out_dir / "rollout_table.md").write_text(markdown)
    out = {"args": {k: str(v) for k, v in vars(args).items()}, "mcap": str(mcap),
           "run": run_info, "report": report}
    (args.out_dir / "rollout.json").write_text(json.dumps(out, indent=1))
    print(markdown)
    print(f"[rollout] wrote {args.out_dir / 'rollout_table.md'}, {args.out_dir / 'rollout.json'}"
          f", {png}; recording {mcap}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
