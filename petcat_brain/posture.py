"""The cat's posture from its recorded state, not from skill labels, and its time budget
next to real pet cats' (no rclpy).

Each sample is classified from the trunk and the legs, in this order: ``fallen`` when tilted
past the fall bar; ``active`` when it moves (planar speed above ``ACTIVE_SPEED``);
``eating`` with the head down (nose below the tail), the front legs bent and the trunk at
the food bowl; ``grooming`` sitting with a fore paw raised; ``sitting`` nose-up on folded
hind legs; ``lying`` when the trunk is down on the floor; ``crouched`` when it is lowered
but off the floor; ``standing`` otherwise. Without the leg angles (``joints`` None) only
the trunk categories are told apart. Bouts are runs of one category; a bout shorter than
``MIN_BOUT_S`` is merged into the one before it (a 40 ms speed blip is not a bout).

The reference is Smit et al. 2024 (*Sensors* 24(8):2623): accelerometry on 28 pet cats, a
week each in summer and winter. Their six behaviours map onto ours one to one, except that
they have no crouch: a crouched cat stands on four still legs, so in the comparison
(``smit_budget``) crouched counts as standing, and is also shown on its own.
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
#: Nose-up (sitting) or nose-down (eating) past this pitch: |projected gravity x| above
#: sin(12 degrees). The sit rests 21 degrees nose-up, eating 22 degrees nose-down.
PITCHED_GRAVITY_X = 0.2
#: Hind thighs folded past this (rad) in a sit (sitting 2.0, standing 0.9, lying 1.17).
SIT_HIND_THIGH = 1.6
#: Front thighs bent past this (rad) with the head down at the bowl (eating 1.3, standing 0.9).
EAT_FRONT_THIGH = 1.1
#: A front thigh swung forward past this (rad) is a raised paw (grooming -0.2, sitting 0.2).
PAW_RAISED_THIGH = 0.0
#: The trunk within this of the food bowl (m) is at the bowl (``brain_core.AT_BOWL``).
AT_BOWL = 0.45
#: Bouts shorter than this (s) are merged into the previous bout.
MIN_BOUT_S = 1.0
CATEGORIES = ("lying", "sitting", "crouched", "standing", "grooming", "eating", "active",
              "fallen")
_FRONT_THIGHS, _HIND_THIGHS = [1, 4], [7, 10]
#: Smit et al. 2024, share of the day (%) per behaviour.
SMIT_2024 = {"lying": 36.7, "sitting": 36.6, "standing": 12.7, "grooming": 5.5,
             "eating": 5.5, "active": 2.8}


def classify(height: np.ndarray, planar_speed: np.ndarray, gravity_z: np.ndarray,
             gravity_x: np.ndarray | None = None, joints: np.ndarray | None = None,
             xy: np.ndarray | None = None, bowl_xy: np.ndarray | None = None) -> np.ndarray:
    """Category name per sample (arrays of one length; ``joints`` (n, 12) in JOINT_NAMES
    order, ``xy`` (n, 2) in the bowl's frame). Sitting, grooming and eating need
    ``gravity_x`` and ``joints``, eating also ``xy`` and ``bowl_xy``."""
    height, speed, gz = (np.asarray(a, dtype=np.float64) for a in
                         (height, planar_speed, gravity_z))
    out = np.full(height.shape, "standing", dtype=object)
    out[height < CROUCHED_HEIGHT] = "crouched"
    out[height < LYING_HEIGHT] = "lying"
    if gravity_x is not None and joints is not None:
        gx = np.asarray(gravity_x, dtype=np.float64)
        q = np.asarray(joints, dtype=np.float64).reshape(-1, 12)
        front, hind = q[:, _FRONT_THIGHS], q[:, _HIND_THIGHS]
        sitting = (gx < -PITCHED_GRAVITY_X) & (hind.min(axis=1) > SIT_HIND_THIGH)
        out[sitting] = "sitting"
        out[sitting & (front.min(axis=1) < PAW_RAISED_THIGH)] = "grooming"
        if xy is not None and bowl_xy is not None:
            at_bowl = np.hypot(*(np.asarray(xy, dtype=np.float64).reshape(-1, 2)
                                 - np.asarray(bowl_xy, dtype=np.float64)[:2]).T) <= AT_BOWL
            out[(gx > PITCHED_GRAVITY_X) & (front.min(axis=1) > EAT_FRONT_THIGH)
                & at_bowl] = "eating"
    out[speed > ACTIVE_SPEED] = "active"
    out[gz > FALLEN_GRAVITY_Z] = "fallen"
    return out


#: The ball within this (m) of the trunk centre is moved by the cat (nudged or batted): what
#: it moves then counts as the cat's (the person's rolls elsewhere do not).
BALL_NEAR_TRUNK = 0.5
#: Lying bouts at least this long (s) are naps, for "where does it nap".
NAP_BOUT_S = 60.0


def ball_pushed_m(ball_xy: np.ndarray, trunk_xy: np.ndarray, trunk_speed: np.ndarray) -> float:
    """How far the cat moved the ball (m): the ball's travel between consecutive samples
    while it was within BALL_NEAR_TRUNK of a moving trunk (planar speed above
    ACTIVE_SPEED), so a ball the person rolls against a still cat does not count (arrays
    of n samples at the same times: (n, 2), (n, 2), (n,))."""
    ball, trunk = (np.asarray(a, dtype=np.float64).reshape(-1, 2) for a in (ball_xy, trunk_xy))
    moving = np.asarray(trunk_speed, dtype=np.float64).reshape(-1) > ACTIVE_SPEED
    if len(ball) < 2:
        return 0.0
    pushing = (np.linalg.norm(ball - trunk, axis=1) <= BALL_NEAR_TRUNK) & moving
    step = np.linalg.norm(np.diff(ball, axis=0), axis=1)
    return float(np.sum(step[pushing[:-1] | pushing[1:]]))


def naps_in_spot(found: list[Bout], t: np.ndarray, in_spot: np.ndarray) -> dict[str, float]:
    """Lying bouts of NAP_BOUT_S or longer, and how many were mostly (> half their samples)
    in a comfort spot (``in_spot`` per sample at times ``t``)."""
    t, in_spot = np.asarray(t, dtype=np.float64), np.asarray(in_spot, dtype=bool)
    naps = [b for b in found if b.category == "lying" and b.seconds >= NAP_BOUT_S]
    inside = 0
    for b in naps:
        sel = (t >= b.start) & (t < b.end)
        inside += int(sel.any() and np.mean(in_spot[sel]) > 0.5)
    return {"naps": len(naps), "in_comfort_spot": inside,
            "in_comfort_spot_pct": 100.0 * inside / len(naps) if naps else None}


def head_down_away_from_bowl(gravity_x: np.ndarray, joints: np.ndarray, xy: np.ndarray,
                             bowl_xy: np.ndarray) -> np.ndarray:
    """Per sample: the eating posture somewhere other than the bowl (should never be)."""
    q = np.asarray(joints, dtype=np.float64).reshape(-1, 12)
    far = np.hypot(*(np.asarray(xy, dtype=np.float64).reshape(-1, 2)
                     - np.asarray(bowl_xy, dtype=np.float64)[:2]).T) > AT_BOWL
    return ((np.asarray(gravity_x) > PITCHED_GRAVITY_X)
            & (q[:, _FRONT_THIGHS].min(axis=1) > EAT_FRONT_THIGH) & far)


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


def smit_budget(ours: dict[str, float]) -> dict[str, float]:
    """Our budget in Smit et al.'s six behaviours (crouched counts as standing; fallen is
    left out, so the six add up to 100 - fallen)."""
    out = {name: ours.get(name, 0.0) for name in SMIT_2024}
    out["standing"] += ours.get("crouched", 0.0)
    return out


def budget_table(ours: dict[str, float]) -> str:
    """Markdown: our budget next to Smit et al. 2024 (with the difference in points)."""
    six = smit_budget(ours)
    rows = ["| behaviour | this cat | pet cats (Smit et al. 2024) | difference |",
            "|---|---|---|---|"]
    for name, theirs in SMIT_2024.items():
        label = "standing (incl. crouched)" if name == "standing" else name
        rows.append(f"| {label} | {six[name]:.1f} % | {theirs:.1f} % | "
                    f"{six[name] - theirs:+.1f} |")
    for name in ("crouched", "fallen"):
        rows.append(f"| {name} | {ours.get(name, 0.0):.1f} % | - | |")
    return "\n".join(rows)
