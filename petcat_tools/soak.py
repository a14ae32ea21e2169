#!/usr/bin/env python3
"""Soak the whole cat for an hour of simulated time and check it stays healthy (issue 8,
item 4).

    python scripts/soak.py                              # 60 sim minutes, lockstep, seed 0
    python scripts/soak.py --minutes 20 --clock realtime --out runs/soak/soak20.json

The graph is bringup/run_all.py's (same node commands, same Supervisor). ``lockstep`` (the
default) advances the sim one control period per motor command, as fast as the loop goes,
so an hour takes less wall time; ``realtime`` paces it to the wall clock. Measured over the
run, in sim time:

- no node dies or is restarted, and no node log holds a Python traceback;
- resident memory of each node, sampled every ``--rss-period`` sim seconds: growth after
  the warm-up (median of the last tenth of the samples over the first) below 5 %;
- upright (projected gravity z < -0.9) at least 95 % of the time, and never fallen
  (tipped past z > -0.5 until upright again) for more than 10 s;
- all six modes visited, each at least twice.

Prints a Markdown table and writes the figures and the raw series as JSON to ``--out``.
Runs on a private ROS_DOMAIN_ID (localhost discovery) unless you set one.
"""

from __future__ import annotations

import argparse
import collections
import os
import pathlib
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]

from petcat_msgs_py.types import Mode  # noqa: E402
from petcat_tools import faults, measure  # noqa: E402
from petcat_tools.fault_inject import STARTUP_CAP_WALL, GraphRun  # noqa: E402

#: Each mode must be entered at least this often.
MIN_VISITS = 2
NODE_NAMES = ("sim", "skills", "brain")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--minutes", type=float, default=60.0, help="simulated minutes to run")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--seed", type=int, default=0, help="seed of the sim and the brain")
    p.add_argument("--warmup", type=float, default=None,
                   help="sim seconds before RSS growth is measured (default: 10 %% of the run, "
                   "at least 60 s)")
    p.add_argument("--rss-period", type=float, default=10.0, help="sim s between RSS samples")
    p.add_argument("--out", type=pathlib.Path, default=REPO / "runs" / "soak" / "soak.json")
    p.add_argument("--log-dir", type=pathlib.Path, default=None,
                   help="node logs (default: a temporary folder, printed)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    args = p.parse_args(argv)
    if args.minutes <= 0:
        p.error("--minutes must be > 0")
    if args.warmup is None:
        args.warmup = max(60.0, 0.1 * args.minutes * 60.0)
    if args.warmup >= args.minutes * 60.0:
        p.error("--warmup must be shorter than the run")
    return args


def cpu_seconds(pid: int) -> float | None:
    """``petcat_tools.measure.cpu_seconds``, None once the process is gone (a node restarted)."""
    try:
        return measure.cpu_seconds(pid)
    except (OSError, IndexError, ValueError):
        return None


def mode_visits(modes: list[tuple[float, float | None, str]]) -> collections.Counter:
    """Entries into each mode (a repeated message of the same mode is not a visit)."""
    visits: collections.Counter = collections.Counter()
    last = None
    for _, _, mode in modes:
        if mode != last:
            visits[mode] += 1
        last = mode
    return visits


def run_soak(args: argparse.Namespace, log=print) -> dict[str, object]:
    run = GraphRun(args.clock, args.seed, str(args.log_dir) if args.log_dir else None, log=log)
    obs = run.observer
    duration = args.minutes * 60.0
    log(f"[soak] {args.minutes:g} simulated minutes, clock {args.clock}, seed {args.seed}; "
        f"node logs in {run.log_dir}")
    started = time.monotonic()
    load_before = os.getloadavg()
    series: dict[str, faults.RssSeries] = {}
    cpu_start: dict[str, float] = {}
    run.start()
    up = None
    t0 = None
    try:
        up = run.wait_until_up(STARTUP_CAP_WALL)
        if up is None:
            raise RuntimeError(f"the graph never stood under brain control within "
                               f"{STARTUP_CAP_WALL:g} s; logs in {run.log_dir}")
        t0 = obs.clock or 0.0
        wall0 = time.monotonic()
        run.posture = faults.PostureLog()  # the window starts now
        modes_before = len(obs.modes)
        for name in NODE_NAMES:
            pid = run.supervisor.pid(name)
            series[name] = faults.RssSeries(name, pid)
            cpu_start[name] = cpu_seconds(pid) or 0.0
        bar = None
        if not args.no_progress:
            from tqdm import tqdm
            bar = tqdm(total=round(duration), desc="sim s", unit="s")
        next_rss = 0.0
        wall_cap = max(4.0 * duration, duration + 300.0)
        while True:
            run.step()
            t = (obs.clock or t0) - t0
            if t >= next_rss:
                next_rss += args.rss_period
                for s in series.values():
                    kb = faults.read_rss_kb(s.pid)
                    if kb is not None:
                        s.samples.append((t, kb))
            if bar is not None and round(t) > bar.n:
                bar.update(round(t) - bar.n)
            if t >= duration:
                break
            if t < -0.5:
                log("[soak] sim time went backwards: the sim restarted")
                break
            if time.monotonic() - wall0 > wall_cap:
                log(f"[soak] only {t:.0f} of {duration:.0f} sim s after {wall_cap:.0f} s wall")
                break
        if bar is not None:
            bar.close()
        sim_span = (obs.clock or t0) - t0
        wall_span = time.monotonic() - wall0
        cpu = {name: ((cpu_seconds(s.pid) or cpu_start[name]) - cpu_start[name]) / wall_span
               for name, s in series.items()}
        alive = {name: run.supervisor.alive(name) for name in run.supervisor.children}
    finally:
        restarts = [(name, code) for _, name, code in run.supervisor.restart_events]
        codes = run.close()
    visits = mode_visits(obs.modes[modes_before:])
    posture = run.posture
    rss = {name: s.growth(args.warmup) for name, s in series.items()}
    rows = figures(args, sim_span, restarts, alive, run.tracebacks(), rss, posture, visits)
    return {
        "command": " ".join(["python", "scripts/soak.py", *sys.argv[1:]]),
        "clock_mode": args.clock,
        "seed": args.seed,
        "sim_s": sim_span,
        "wall_s": time.monotonic() - started,
        "window_wall_s": wall_span,
        "real_time_factor": sim_span / wall_span if wall_span > 0 else None,
        "graph_up_after_wall_s": up,
        "load_avg_before": load_before,
        "load_avg_after": os.getloadavg(),
        "cpu_count": os.cpu_count(),
        "cpu_cores_per_node": cpu,
        "restarts": restarts,
        "alive_before_stop": alive,
        "exit_codes": codes,
        "rss": rss,
        "rss_samples": {name: s.samples for name, s in series.items()},
        "upright_fraction": posture.upright_fraction,
        "fallen_stretches_s": posture.stretches,
        "mode_visits": dict(visits),
        "commands_audited": obs.audit.good + obs.audit.bad_total,
        "bad_commands": dict(obs.audit.bad),
        "sim_rejected_total": obs.sim_rejections.total,
        "rows": rows,
        "log_dir": run.log_dir,
    }


def figures(args: argparse.Namespace, sim_span: float, restarts: list, alive: dict,
            traces: dict[str, int], rss: dict[str, dict[str, float]],
            posture: faults.PostureLog, visits: collections.Counter) -> list[dict[str, object]]:
    duration = args.minutes * 60.0
    rows: list[dict[str, object]] = [
        {"figure": "simulated time", "value": sim_span, "limit": f">= {duration:g} s",
         "pass": sim_span >= duration - 1e-6},
        {"figure": "node restarts", "value": len(restarts), "limit": "0",
         "pass": not restarts and all(alive.values())},
        {"figure": "Python tracebacks in node logs", "value": sum(traces.values()),
         "limit": "0", "pass": sum(traces.values()) == 0},
    ]
    for name, g in rss.items():
        growth = g.get("growth", float("nan"))
        rows.append({"figure": f"RSS growth after {args.warmup:g} s warm-up: {name}",
                     "value": growth,
                     "detail": (f"{g.get('rss_start_mb', float('nan')):.1f} -> "
                                f"{g.get('rss_end_mb', float('nan')):.1f} MB "
                                f"({int(g['samples'])} samples)"),
                     "limit": f"< {faults.TARGET_RSS_GROWTH:.0%}",
                     "pass": growth == growth and growth < faults.TARGET_RSS_GROWTH})
    rows.append({"figure": "upright (projected gravity z < -0.9)",
                 "value": posture.upright_fraction,
                 "limit": f">= {faults.TARGET_UPRIGHT_FRACTION:.0%}",
                 "pass": posture.upright_fraction >= faults.TARGET_UPRIGHT_FRACTION})
    rows.append({"figure": "longest fallen stretch (s)", "value": posture.longest_fallen,
                 "detail": f"{posture.falls} falls",
                 "limit": f"< {faults.TARGET_LONGEST_FALLEN_S:g} s",
                 "pass": posture.longest_fallen < faults.TARGET_LONGEST_FALLEN_S})
    every = [m.value for m in Mode]
    rows.append({"figure": "modes visited (entries each)",
                 "value": len([m for m in every if visits[m] > 0]),
                 "detail": ", ".join(f"{m} {visits[m]}" for m in every),
                 "limit": f"all {len(every)}, each >= {MIN_VISITS}",
                 "pass": all(visits[m] >= MIN_VISITS for m in every)})
    return rows


TABLE_COLUMNS = ("figure", "value", "detail", "limit", "pass")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    result = run_soak(args)
    print()
    print(faults.format_table(result["rows"], TABLE_COLUMNS))
    cpu = ", ".join(f"{k} {v:.2f}" for k, v in result["cpu_cores_per_node"].items())
    print(f"\nclock {result['clock_mode']}: {result['sim_s']:.0f} sim s in "
          f"{result['window_wall_s']:.0f} s wall (real-time factor "
          f"{result['real_time_factor']:.2f}); CPU cores per node: {cpu}; load average "
          f"{result['load_avg_before'][0]:.2f} before, {result['load_avg_after'][0]:.2f} after "
          f"({result['cpu_count']} CPUs); {result['commands_audited']} motor commands, bad: "
          f"{result['bad_commands'] or 0}, sim rejections {result['sim_rejected_total']}")
    faults.write_json(args.out, result)
    print(f"JSON: {args.out}")
    return 0 if all(r["pass"] for r in result["rows"]) else 1


if __name__ == "__main__":
    sys.exit(main())
