"""The cat's posture from its recorded state, not from skill labels, and its time budget
next to real pet cats' (no rclpy).

Each odometry sample is classified from the trunk: ``active`` when it moves (planar speed
above ``ACTIVE_SPEED``), ``fallen`` when tilted past the fall bar, ``lying`` when the trunk is
down on the floor, ``crouched`` when it is lowered but off the floor, ``standing`` otherwise.
Bouts are runs of one category; a bout shorter than ``MIN_BOUT_S`` is merged into the one
before it (a 40 ms speed blip is not a bout of activity).

The reference is Smit et al. 2024 (*Sensors* 24(8):2623): accelerometry on 28 pet cats, a
week each in summer and winter. Their lying, standing and active map onto ours; sitting,
grooming and eating have no counterpart yet (the cat has no sit, no grooming motion and no
bowl), so they are shown as not measured, and ``crouched`` has no category of theirs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from petcat_skills.fall import FALLEN_GRAVITY_Z

#: Planar trunk speed (m/s) above which the cat counts as moving.
ACTIVE_SPEED = 0.10
#: Trunk height (m) below which it lies (the belly pose rests at about 0.10 m).
LYING_HEIGHT = 0.14
#: Trunk height (m) below which a still cat is crouched (it stands at about 0.28 m).
CROUCHED_HEIGHT = 0.22
#: Bouts shorter than this (s) are merged into the previous bout.
MIN_BOUT_S = 1.0
CATEGORIES = ("lying", "crouched", "standing", "active", "fallen")
#: Smit et al. 2024, share of the day (%) per behaviour.
SMIT_2024 = {"lying": 36.7, "sitting": 36.6, "standing": 12.7, "grooming": 5.5,
             "eating": 5.5, "active": 2.8}


def classify(height: np.ndarray, planar_speed: np.ndarray, gravity_z: np.ndarray
             ) -> np.ndarray:
    """Category name per sample (arrays of one length)."""
    height, speed, gz = (np.asarray(a, dtype=np.float64) for a in
                         (height, planar_speed, gravity_z))
    out = np.full(height.shape, "standing", dtype=object)
    out[height < CROUCHED_HEIGHT] = "crouched"
    out[height < LYING_HEIGHT] = "lying"
    out[speed > ACTIVE_SPEED] = "active"
    out[gz > FALLEN_GRAVITY_Z] = "fallen"
    return out


@dataclass(frozen=True)
class Bout:
    category: str
    start: float
    end: float

    @property
    def seconds(self) -> float:
        return self.end - self.start


def bouts(t: np.ndarray, categories: np.ndarray, end: float | None = None) -> list[Bout]:
    """Runs of one category over the samples at times ``t`` (sorted); the last runs to
    ``end`` (default: the last sample). Runs shorter than ``MIN_BOUT_S`` join the previous."""
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        return []
    end = float(t[-1]) if end is None else float(end)
    raw: list[Bout] = []
    start = 0
    for i in range(1, t.size + 1):
        if i == t.size or categories[i] != categories[start]:
            stop = float(t[i]) if i < t.size else end
            raw.append(Bout(str(categories[start]), float(t[start]), stop))
            start = i
    merged: list[Bout] = []
    for b in raw:
        if merged and (b.seconds < MIN_BOUT_S or b.category == merged[-1].category):
            merged[-1] = Bout(merged[-1].category, merged[-1].start, b.end)
        else:
            merged.append(b)
    return merged


def budget(bout_list: list[Bout]) -> dict[str, float]:
    """Percent of the time per category."""
    total = sum(b.seconds for b in bout_list)
    return {c: (100.0 * sum(b.seconds for b in bout_list if b.category == c) / total
                if total > 0 else 0.0) for c in CATEGORIES}


def bout_stats(bout_list: list[Bout], category: str) -> dict[str, float]:
    """Count, median and longest bout (s) of ``category``."""
    s = [b.seconds for b in bout_list if b.category == category]
    if not s:
        return {"n": 0}
    return {"n": len(s), "median_s": float(np.median(s)), "longest_s": float(max(s)),
            "mean_s": float(np.mean(s))}


def budget_table(ours: dict[str, float]) -> str:
    """Markdown: our budget next to Smit et al. 2024."""
    rows = ["| behaviour | this cat | pet cats (Smit et al. 2024) |", "|---|---|---|"]
    for name in ("lying", "sitting", "standing", "grooming", "eating", "active"):
        mine = f"{ours[name]:.1f} %" if name in ours else "not measured"
        rows.append(f"| {name} | {mine} | {SMIT_2024[name]:.1f} % |")
    for name in ("crouched", "fallen"):
        rows.append(f"| {name} | {ours[name]:.1f} % | - |")
    return "\n".join(rows)
