"""The rollout report (the paper's Table 1 and friends) from an MCAP recording of the graph.

Plain Python, no rclpy: reads the file with ``mcap`` and ``mcap_ros2``'s decoder. Every
time is simulated time. /imu/data carries stamps; /petcat/mode and /petcat/active_skill
are plain strings, so each is given the sim time of the newest /clock recorded before it (the
recorder's log time orders them).

    from petcat_tools.rollout_report import load_recording, analyse, table_markdown
    rec = load_recording("run.mcap")
    report = analyse(rec, start=rec.first_mode_time, duration=300)
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass, field

import numpy as np

from petcat_brain import posture
from petcat_brain.metrics import run_lengths, timeline_metrics
from petcat_msgs_py import robot, topics
from petcat_msgs_py.types import GET_UP_SKILL as GET_UP
from petcat_msgs_py.types import Mode, MotorCommand, projected_gravity
from petcat_skills.fall import LEVEL_GRAVITY_Z


@dataclass
class Recording:
    """The parts of a recording the report needs, all in simulated seconds."""

    clock: np.ndarray  # sim time of each /clock, in log order
    modes: list[tuple[float, str]] = field(default_factory=list)  # (sim t, mode) on change
    skills: list[tuple[float, str]] = field(default_factory=list)  # (sim t, skill) on change
    imu_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    imu_gz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: sim time of each /petcat/motor_command whose targets (rows with kp > 0) leave the
    #: range a real Go1 may be sent, and how many commands there were in all
    outside_go1_range_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    command_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: /odom stamps, trunk height and planar speed (the posture's inputs)
    odom_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    odom_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: projected gravity x (nose up < 0) at each /imu/data stamp
    imu_gx: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: /joint_states stamps and positions (n, 12) in JOINT_NAMES order
    joint_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_q: np.ndarray = field(default_factory=lambda: np.zeros((0, robot.NUM_JOINTS)))
    #: /petcat/play_target stamps and the ball's xy
    ball_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def first_mode_time(self) -> float | None:
        return self.modes[0][0] if self.modes else None

    @property
    def end_time(self) -> float:
        return float(self.clock.max()) if len(self.clock) else 0.0


def _dedup(events: list[tuple[float, str]]) -> list[tuple[float, str]]:
    out: list[tuple[float, str]] = []
    for t, value in events:
        if not out or out[-1][1] != value:
            out.append((t, value))
    return out


def load_recording(path: str | pathlib.Path) -> Recording:
    """Read /clock, /petcat/mode, /petcat/active_skill, /imu/data, /odom, /joint_states,
    /petcat/play_target and /petcat/motor_command from an MCAP file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    clock_log, clock_sim = [], []
    strings: dict[str, list[tuple[int, str]]] = {topics.MODE: [], topics.ACTIVE_SKILL: []}
    imu_t, imu_gz, imu_gx = [], [], []
    joint_t, joint_q, ball_t, ball_xy, odom_xy = [], [], [], [], []
    command_log, outside_log = [], []
    odom_t, odom_z, odom_speed = [], [], []
    q_col, kp_col = MotorCommand.FIELDS.index("q"), MotorCommand.FIELDS.index("kp")
    wanted = [topics.CLOCK, topics.MODE, topics.ACTIVE_SKILL, topics.IMU, topics.MOTOR_COMMAND,
              topics.ODOM, topics.JOINT_STATES, topics.PLAY_TARGET]
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        messages = [(c.topic, m.log_time, msg) for _, c, m, msg
                    in reader.iter_decoded_messages(wanted, log_time_order=True)]
    for topic, log_ns, msg in messages:
        if topic == topics.CLOCK:
            clock_log.append(log_ns)
            clock_sim.append(msg.clock.sec + msg.clock.nanosec * 1e-9)
        elif topic == topics.IMU:
            q = msg.orientation
            imu_t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            g = projected_gravity(np.array([q.w, q.x, q.y, q.z]))
            imu_gz.append(float(g[2]))
            imu_gx.append(float(g[0]))
        elif topic == topics.JOINT_STATES:
            index = {name: i for i, name in enumerate(msg.name)}
            if not all(name in index for name in robot.JOINT_NAMES):
                continue  # malformed: the skills reject it too
            joint_t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            joint_q.append([msg.position[index[name]] for name in robot.JOINT_NAMES])
        elif topic == topics.PLAY_TARGET:
            ball_t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            ball_xy.append([msg.point.x, msg.point.y])
        elif topic == topics.ODOM:
            odom_t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            odom_z.append(msg.pose.pose.position.z)
            odom_xy.append([msg.pose.pose.position.x, msg.pose.pose.position.y])
            odom_speed.append(float(np.hypot(msg.twist.twist.linear.x, msg.twist.twist.linear.y)))
        elif topic == topics.MOTOR_COMMAND:
            rows = np.asarray(msg.data, dtype=float)
            if rows.size != robot.NUM_JOINTS * len(MotorCommand.FIELDS):
                continue  # malformed: the sim rejects it too
            rows = rows.reshape(robot.NUM_JOINTS, -1)
            command_log.append(log_ns)
            if np.any(robot.stiff_targets_outside_enforce_range(rows[:, q_col], rows[:, kp_col])):
                outside_log.append(log_ns)
        else:
            strings[topic].append((log_ns, msg.data))
    log = np.asarray(clock_log, dtype=np.int64)
    sim = np.asarray(clock_sim, dtype=float)

    def sim_time_of(log_ns: int) -> float:
        if len(sim) == 0:
            return 0.0
        # A latched string published before the first /clock belongs to the start.
        i = max(0, int(np.searchsorted(log, log_ns, side="right")) - 1)
        return float(sim[i])

    def timed(name: str) -> list[tuple[float, str]]:
        return _dedup([(sim_time_of(t), v) for t, v in strings[name]])

    order = np.argsort(imu_t, kind="stable")
    o = np.argsort(odom_t, kind="stable")
    j = np.argsort(joint_t, kind="stable")
    b = np.argsort(ball_t, kind="stable")
    return Recording(clock=sim, modes=timed(topics.MODE), skills=timed(topics.ACTIVE_SKILL),
                     imu_t=np.asarray(imu_t)[order], imu_gz=np.asarray(imu_gz)[order],
                     imu_gx=np.asarray(imu_gx)[order],
                     odom_t=np.asarray(odom_t)[o], odom_z=np.asarray(odom_z)[o],
                     odom_speed=np.asarray(odom_speed)[o],
                     odom_xy=np.asarray(odom_xy, dtype=float).reshape(-1, 2)[o],
                     joint_t=np.asarray(joint_t)[j],
                     joint_q=np.asarray(joint_q, dtype=float).reshape(-1, robot.NUM_JOINTS)[j],
                     ball_t=np.asarray(ball_t)[b],
                     ball_xy=np.asarray(ball_xy, dtype=float).reshape(-1, 2)[b],
                     outside_go1_range_t=np.array([sim_time_of(t) for t in outside_log]),
                     command_t=np.array([sim_time_of(t) for t in command_log]))


def segments(events: list[tuple[float, str]], start: float, end: float
             ) -> list[tuple[str, float, float]]:
    """Piecewise-constant (value, t_from, t_to) over [start, end] from change events; the
    value active at ``start`` is the last event at or before it."""
    out: list[tuple[str, float, float]] = []
    for i, (t, value) in enumerate(events):
        t_next = events[i + 1][0] if i + 1 < len(events) else end
        lo, hi = max(t, start), min(t_next, end)
        if hi > lo:
            out.append((value, lo, hi))
    return out


def _stats(values: np.ndarray) -> dict[str, float]:
    if not len(values):
        return {"n": 0}
    a = np.asarray(values)
    return {"n": len(values), "mean": float(a.mean()), "std": float(a.std()),
            "median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}


def analyse(rec: Recording, start: float | None = None, duration: float | None = None,
            top_k: int = 3) -> dict[str, object]:
    """Table 1 rows, switch rates, skill run-lengths (``petcat_brain.metrics``' rules), time
    upright and falls over [start, start + duration] (default: first mode to the end of the
    recording)."""
    if start is None:
        start = rec.first_mode_time if rec.first_mode_time is not None else (
            float(rec.clock.min()) if len(rec.clock) else 0.0)
    end = rec.end_time if duration is None else min(rec.end_time, start + duration)
    span = max(0.0, end - start)
    m = timeline_metrics(rec.modes, rec.skills, start, end, [mode.value for mode in Mode])
    skill_segs = segments(rec.skills, start, end)
    rows = [{"mode": mode, **v,
             "top_dispatches": list(m["skill_dispatches"].get(mode, {}).items())[:top_k]}
            for mode, v in m["modes"].items()]

    in_window = (rec.imu_t >= start) & (rec.imu_t <= end)
    gz = rec.imu_gz[in_window]
    upright_fraction = float(np.mean(gz < LEVEL_GRAVITY_Z)) if len(gz) else None
    get_ups = [hi - lo for s, lo, hi in skill_segs if s == GET_UP]
    # A get_up still running at the end has not finished: its time is a lower bound.
    unfinished = bool(skill_segs and skill_segs[-1][0] == GET_UP)
    minutes = span / 60.0 if span > 0 else float("nan")
    return {
        "window_s": [start, end],
        "span_s": span,
        "table": rows,
        "mode_switches": m["mode_changes"],
        "mode_switches_per_min": m["mode_changes"] / minutes if span else None,
        "skill_switches": m["skill_switches"],
        "skill_switches_per_min": m["skill_switches"] / minutes if span else None,
        "skill_run_length_s": _stats(run_lengths(rec.skills, start, end)),
        "median_skill_run_length_s": m["median_run_length_s"],
        "imu_samples": int(len(gz)),
        "upright_fraction": upright_fraction,
        "time_upright_s": upright_fraction * span if upright_fraction is not None else None,
        "falls": len(get_ups),
        "motor_commands": int(np.sum((rec.command_t >= start) & (rec.command_t <= end))),
        "motor_commands_outside_go1_range": int(np.sum(
            (rec.outside_go1_range_t >= start) & (rec.outside_go1_range_t <= end))),
        "get_up_time_s": _stats(np.asarray(get_ups)),
        "last_get_up_unfinished": unfinished,
        "posture": posture_report(rec, start, end),
        "mode_segments": [list(s) for s in segments(rec.modes, start, end)],
        "skill_segments": [list(s) for s in skill_segs],
    }


def _nearest(t_from: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``values`` (sampled at ``t_from``, sorted) at the nearest sample at or before ``t``."""
    i = np.clip(np.searchsorted(t_from, t, side="right") - 1, 0, len(t_from) - 1)
    return values[i]


def posture_report(rec: Recording, start: float, end: float) -> dict[str, object]:
    """The posture budget (percent per category), bouts, naps in comfort spots, the eating
    posture away from the bowl and the ball the cat moved, from the recorded /odom,
    /imu/data, /joint_states and /petcat/play_target over the window
    (``petcat_brain.posture``; the room's bowl and comfort spots from ``petcat_sim.scene``)."""
    from petcat_brain.decision import default_entities, in_nap_spot, nap_footprints

    inside = (rec.odom_t >= start) & (rec.odom_t <= end)
    t = rec.odom_t[inside]
    if t.size == 0:
        return {"samples": 0}
    gz = (np.interp(t, rec.imu_t, rec.imu_gz) if len(rec.imu_t) else np.full(t.size, -1.0))
    gx = np.interp(t, rec.imu_t, rec.imu_gx) if len(rec.imu_gx) else None
    q = _nearest(rec.joint_t, rec.joint_q, t) if len(rec.joint_t) else None
    xy = rec.odom_xy[inside] if len(rec.odom_xy) else np.zeros((t.size, 2))
    entities = default_entities()
    bowl = next((np.asarray(e.center[:2]) for e in entities if e.has_tag("food")), None)
    cats = posture.classify(rec.odom_z[inside], rec.odom_speed[inside], gz, gravity_x=gx,
                            joints=q, xy=xy, bowl_xy=bowl)
    found = posture.bouts(t, cats, end=end)
    spots = nap_footprints(entities)
    out: dict[str, object] = {
        "samples": int(t.size), "legs_recorded": q is not None,
        "budget_percent": posture.budget(found),
        "smit_budget_percent": posture.smit_budget(posture.budget(found)),
        "lying_bouts": posture.bout_stats(found, "lying"),
        "sitting_bouts": posture.bout_stats(found, "sitting"),
        "active_bouts": posture.bout_stats(found, "active"),
        "naps": posture.naps_in_spot(found, t, np.array([in_nap_spot(p, spots) for p in xy])),
        "bouts": [[b.category, b.start, b.end] for b in found]}
    if gx is not None and q is not None and bowl is not None:
        away = posture.head_down_away_from_bowl(gx, q, xy, bowl)
        dt = np.diff(t, append=end)
        out["head_down_away_from_bowl_s"] = float(np.sum(dt[away]))
    if len(rec.ball_t):
        out["ball_pushed_m"] = posture.ball_pushed_m(_nearest(rec.ball_t, rec.ball_xy, t), xy,
                                                     rec.odom_speed[inside])
    return out


def _fmt(value: float | None, spec: str = ".1f") -> str:
    return "-" if value is None else format(value, spec)


def table_markdown(report: dict[str, object]) -> str:
    """Table 1 plus the summary numbers, as Markdown."""
    lines = ["| Mode | n | Mean (s) | Std (s) | Top skill dispatches |",
             "|---|---:|---:|---:|---|"]
    for row in report["table"]:
        top = ", ".join(f"{s}:{n}" for s, n in row["top_dispatches"]) or "-"
        lines.append(f"| {row['mode']} | {row['visits']} | {_fmt(row['mean_dwell_s'])} | "
                     f"{_fmt(row['std_dwell_s'])} | `{top}` |")
    g = report["get_up_time_s"]
    upright = report["upright_fraction"]
    lines += [
        "",
        f"- simulated window: {report['span_s']:.1f} s "
        f"(t = {report['window_s'][0]:.1f} .. {report['window_s'][1]:.1f} s)",
        f"- mode switches: {report['mode_switches']} "
        f"({_fmt(report['mode_switches_per_min'], '.2f')} / min); skill switches: "
        f"{report['skill_switches']} ({_fmt(report['skill_switches_per_min'], '.2f')} / min)",
        f"- median skill run-length: {_fmt(report['median_skill_run_length_s'], '.2f')} s",
        f"- time upright (projected gravity z < {LEVEL_GRAVITY_Z}): "
        + ("-" if upright is None else f"{100 * upright:.1f} % ({report['time_upright_s']:.1f} s"
           f", {report['imu_samples']} IMU samples)"),
        f"- falls (get_up episodes): {report['falls']}"
        + (f"; get-up time mean {g['mean']:.2f} s, max {g['max']:.2f} s" if g.get("n") else "")
        + (" (the last one still running at the end)" if report["last_get_up_unfinished"]
           else ""),
        f"- motor commands with a joint target outside the Go1 range: "
        f"{report['motor_commands_outside_go1_range']} of {report['motor_commands']}",
    ]
    pose = report.get("posture", {})
    if pose.get("samples"):
        lines += ["", "Posture from the recorded trunk and legs (petcat_brain.posture), against "
                  "pet cats:", "", posture.budget_table(pose["budget_percent"]), ""]
        for name in ("lying", "sitting", "active"):
            b = pose[f"{name}_bouts"]
            lines.append(f"- {name} bouts: {b['n']}" + (
                f", median {b['median_s']:.1f} s, longest {b['longest_s']:.1f} s"
                if b["n"] else ""))
        naps = pose["naps"]
        lines.append(f"- naps (lying bouts >= {posture.NAP_BOUT_S:.0f} s): {naps['naps']}, "
                     f"{naps['in_comfort_spot']} in a comfort spot (bed, couch, sunny patch)")
        if "head_down_away_from_bowl_s" in pose:
            lines.append(f"- the eating posture away from the food bowl: "
                         f"{pose['head_down_away_from_bowl_s']:.1f} s")
        if "ball_pushed_m" in pose:
            lines.append(f"- ball moved by the cat (within {posture.BALL_NEAR_TRUNK} m of the "
                         f"moving trunk): {pose['ball_pushed_m']:.1f} m")
    return "\n".join(lines) + "\n"


def plot_budget(report: dict[str, object] | list[dict[str, object]],
                path: str | pathlib.Path, labels: list[str] | None = None,
                title: str = "posture budget") -> None:
    """Stacked bars: the posture budget of one report (or one bar per report, ``labels``)
    and Smit et al. 2024's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reports = report if isinstance(report, list) else [report]
    labels = labels or ["this cat"] * len(reports)
    names = ["lying", "sitting", "crouched", "standing", "grooming", "eating", "active",
             "fallen"]
    columns = {label: [r["posture"]["budget_percent"].get(n, 0.0) for n in names]
               for label, r in zip(labels, reports, strict=True)}
    columns["pet cats\n(Smit et al. 2024)"] = [posture.SMIT_2024.get(n, 0.0) for n in names]
    fig, ax = plt.subplots(figsize=(3.5 + 1.0 * len(columns), 4.5))
    bottoms = [0.0] * len(columns)
    colors = plt.cm.tab10.colors
    for i, name in enumerate(names):
        heights = [columns[k][i] for k in columns]
        ax.bar(list(columns), heights, bottom=bottoms, label=name, color=colors[i % 10])
        bottoms = [b + h for b, h in zip(bottoms, heights, strict=True)]
    ax.set_ylabel("% of the time")
    ax.set_ylim(0, 100)
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_timeline(report: dict[str, object], rec: Recording, path: str | pathlib.Path) -> None:
    """Mode and skill bands over sim time, with projected gravity z below them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start, end = report["window_s"]
    fig, (ax, ax_g) = plt.subplots(2, 1, figsize=(12, 4.2), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    cmap = plt.get_cmap("tab10")
    labels: dict[str, object] = {}
    for row_y, segs in ((1.0, report["mode_segments"]), (0.0, report["skill_segments"])):
        for value, lo, hi in segs:
            color = labels.setdefault(value, cmap(len(labels) % 10))
            ax.broken_barh([(lo - start, hi - lo)], (row_y - 0.4, 0.8), color=color,
                           label=value)
    handles, names = ax.get_legend_handles_labels()
    unique = dict(zip(names, handles, strict=False))
    ax.legend(unique.values(), unique.keys(), loc="upper left", bbox_to_anchor=(1.0, 1.0),
              fontsize=8)
    ax.set_yticks([0, 1], ["skill", "mode"])
    ax.set_title("petcat rollout: mode and active skill over simulated time")
    sel = (rec.imu_t >= start) & (rec.imu_t <= end)
    ax_g.plot(rec.imu_t[sel] - start, rec.imu_gz[sel], lw=0.8)
    ax_g.axhline(LEVEL_GRAVITY_Z, color="gray", ls="--", lw=0.8)
    ax_g.set_ylabel("gravity z")
    ax_g.set_xlabel("simulated time since the first mode (s)")
    ax_g.set_xlim(0, max(1e-3, end - start))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
