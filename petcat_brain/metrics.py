"""The paper's Table 1 measurements from a timeline of mode and skill changes (no rclpy).

One implementation for both sources: in-process rollouts (``petcat_brain.rollout``, from the
attractor's history and the env's skill switches) and recordings of the graph
(``petcat_tools.rollout_report``, from /petcat/mode and /petcat/active_skill in an MCAP file).

The rules, over a window [start, end] of sim time:

- a **mode visit** runs from its change to the next change (or the window's end), clipped
  to the window; its time counts in the mode's time, its dwell in the mean and std only when
  the visit is **completed**: it began and ended inside the window (a visit cut by either
  edge would bias the mean down);
- a **skill switch** is a change of the executor's active skill inside the window that has
  a skill before it (the first activation of a run is not a switch), counted in the mode
  active at that instant (``"none"`` without modes);
- a **run length** is the time between two consecutive skill changes inside the window (the
  runs cut by the window's edges are left out, like the dwell of an unfinished visit).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

Events = Sequence[tuple[float, str]]


def mode_visits(modes: Events, start: float, end: float
                ) -> list[tuple[str, float, float, bool]]:
    """(mode, entered, left, completed) of every visit overlapping the window, in order."""
    changes = [(t, m) for t, m in modes if t <= end]
    visits = []
    for i, (t, mode) in enumerate(changes):
        ended = i + 1 < len(changes)
        left = changes[i + 1][0] if ended else end
        if left > start or t >= start:
            visits.append((mode, max(t, start), left, ended and t >= start))
    return visits


def value_at(events: Events, t: float, default: str = "none") -> str:
    """The value of the last event at or before ``t``."""
    current = default
    for te, value in events:
        if te > t:
            break
        current = value
    return current


def run_lengths(skills: Events, start: float, end: float) -> np.ndarray:
    """Seconds between consecutive skill changes inside the window."""
    times = [t for t, _ in skills if start <= t <= end]
    return np.diff(times) if len(times) > 1 else np.zeros(0)


def timeline_metrics(modes: Events, skills: Events, start: float, end: float,
                     mode_names: Sequence[str]) -> dict:
    """Per-mode visits, dwell and time; skill dispatches per mode; switch rate, run lengths
    and the interval CV (std / mean of the run lengths; 0 = metronomic)."""
    duration = end - start
    visits = mode_visits(modes, start, end)
    per_mode: dict[str, dict] = {}
    for mode in list(mode_names) + sorted({v[0] for v in visits} - set(mode_names)):
        mine = [v for v in visits if v[0] == mode]
        dwell = [left - entered for _, entered, left, done in mine if done]
        per_mode[mode] = {
            "visits": len(mine),
            "completed": len(dwell),
            "mean_dwell_s": float(np.mean(dwell)) if dwell else None,
            "std_dwell_s": float(np.std(dwell)) if dwell else None,
            "time_s": float(sum(left - entered for _, entered, left, _ in mine)),
        }

    in_window = [(i, t, s) for i, (t, s) in enumerate(skills) if start <= t <= end]
    switches = [(t, s) for i, t, s in in_window if i > 0 and skills[i - 1][1] != s]
    dispatches: Counter = Counter()
    for t, skill in switches:
        dispatches[(value_at(modes, t) if visits else "none", skill)] += 1
    runs = run_lengths(skills, start, end)
    by_mode: dict[str, dict[str, int]] = {}
    for (mode, skill), n in dispatches.items():
        by_mode.setdefault(mode, {})[skill] = n
    return {
        "duration_s": duration,
        "modes": per_mode,
        "modes_visited": sum(1 for m in per_mode.values() if m["visits"] > 0),
        "mode_changes": max(len(visits) - 1, 0),
        "skill_dispatches": {m: dict(sorted(d.items(), key=lambda kv: -kv[1]))
                             for m, d in sorted(by_mode.items())},
        "skill_switches": len(switches),
        "switches_per_min": len(switches) / (duration / 60.0) if duration > 0 else 0.0,
        "median_run_length_s": float(np.median(runs)) if runs.size else None,
        "mean_run_length_s": float(np.mean(runs)) if runs.size else None,
        "switch_interval_cv": float(np.std(runs) / np.mean(runs)) if runs.size > 1 else None,
    }
