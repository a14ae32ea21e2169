"""Fault injection and soak measurement core (no rclpy): what a kill schedule is, what counts
as a bad motor command, upright/fallen bookkeeping, memory growth, and the result table.

``scripts/fault_inject.py`` and ``scripts/soak.py`` run the graph and feed what they observe
into these classes; ``tests/test_faults.py`` uses them for the short CI versions. Times are
sim seconds unless a name ends in ``_wall``.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros import codec
from petcat_msgs_py.types import DAMPING_SKILL, GET_UP_SKILL, MotorCommand, quat_to_matrix
from petcat_skills.fall import FALLEN_GRAVITY_Z, LEVEL_GRAVITY_Z

#: The nodes the fault injector kills, in turn.
NODES = ("skills", "brain", "sim")
#: Round-off allowed against a limit (sim times are sums of 4 ms steps).
LIMIT_EPSILON = 1e-6
#: The figures issue 8 asks for, and their limits.
TARGET_DAMPING_SIM_S = 0.100
TARGET_RESPAWN_WALL_S = 2.0
TARGET_RECOVERY_WALL_S = 10.0
#: A restarted sim's clock starts at zero again: the brain must go on deciding (its period
#: is at most 4 s of sim time), not stall for many seconds.
TARGET_DECISION_AFTER_RESTART_S = 8.0
TARGET_RSS_GROWTH = 0.05
TARGET_UPRIGHT_FRACTION = 0.95
TARGET_LONGEST_FALLEN_S = 10.0
#: Trunk height (m) above which a robot in ``stay`` or ``walk`` counts as standing (home pose
#: 0.278 m, a damped collapse rests at about 0.1 m).
STANDING_HEIGHT = 0.2
#: A trunk this much (m) below its height at the fault still counts as restored.
HEIGHT_SLACK = 0.03
#: Skills that keep the trunk at standing height (lie_belly and crouch are low on purpose).
STANDING_SKILLS = ("stay", "walk")
#: What shows that a respawned node is up again.
FIRST_OUTPUT = {"skills": "motor command", "brain": "mode or diagnostics", "sim": "/clock"}
#: Skills that are not brain control.
NOT_BRAIN_CONTROL = (DAMPING_SKILL, GET_UP_SKILL)


# --------------------------------------------------------------------------- the schedule


@dataclass(frozen=True)
class Kill:
    """One planned SIGKILL: which node, and how long (sim s) after the graph recovered."""

    index: int
    node: str
    wait: float


def kill_schedule(kills_per_node: int, seed: int, nodes: Sequence[str] = NODES,
                  wait_range: tuple[float, float] = (2.0, 8.0)) -> list[Kill]:
    """The nodes in turn, ``kills_per_node`` rounds; each kill comes a seeded random time
    after the graph is back under brain control (so it may hit any skill or phase)."""
    if kills_per_node < 0:
        raise ValueError("kills_per_node must be >= 0")
    rng = np.random.default_rng(seed)
    plan = []
    for _ in range(kills_per_node):
        for node in nodes:
            plan.append(Kill(len(plan), node, float(rng.uniform(*wait_range))))
    return plan


# --------------------------------------------------------------------------- motor commands


class CommandAudit:
    """Every /petcat/motor_command the physics receives, checked against the contract (the
    same validation the sim applies): counts of good ones and of each kind of bad one."""

    def __init__(self) -> None:
        self.good = 0
        self.bad: Counter[str] = Counter()
        self.max_abs_tau = 0.0
        self.first_bad = ""

    def check(self, msg: object) -> MotorCommand | None:
        """Decode and validate one Float64MultiArray; None (and counted) when it is bad."""
        try:
            cmd = codec.decode_motor_command(msg)
        except ContractError as exc:
            self._bad(exc.reason, str(exc))
            return None
        except Exception as exc:  # noqa: BLE001 - anything undecodable is a bad command
            self._bad("undecodable", repr(exc))
            return None
        if not np.all(np.isfinite(cmd.as_matrix())):  # the validator rules this out
            self._bad("non_finite", "non-finite value")
            return None
        self.good += 1
        self.max_abs_tau = max(self.max_abs_tau, float(np.max(np.abs(cmd.tau))))
        return cmd

    def _bad(self, reason: str, text: str) -> None:
        self.bad[reason] += 1
        self.first_bad = self.first_bad or text

    @property
    def bad_total(self) -> int:
        return sum(self.bad.values())


class SimRejections:
    """The sim's own rejection counter (``rejected_total`` on its /diagnostics), summed over
    sim processes: a restarted sim starts from zero, recognised by its commands_accepted
    counter going down."""

    def __init__(self) -> None:
        self._banked = 0
        self._current = 0
        self._accepted = -1
        self.incarnations = 0

    def update(self, values: dict[str, str]) -> None:
        accepted = int(float(values.get("commands_accepted", "0")))
        rejected = int(values.get("rejected_total", "0"))
        if accepted < self._accepted:
            self._banked += self._current
            self._current = 0
            self.incarnations += 1
        elif self._accepted < 0:
            self.incarnations = 1
        self._accepted = accepted
        self._current = max(self._current, rejected)

    @property
    def total(self) -> int:
        return self._banked + self._current


# --------------------------------------------------------------------------- posture


def gravity_z(orientation_wxyz: Sequence[float]) -> float:
    """Projected gravity z in the body frame (-1 upright, > -0.5 fallen)."""
    return float(-quat_to_matrix(np.asarray(orientation_wxyz, dtype=np.float64))[2, 2])


class PostureLog:
    """Trunk samples (sim time, projected gravity z, height) -> upright fraction and fallen
    stretches. A stretch starts when the trunk tips past the executor's fallen test
    (z > -0.5) and ends when it is upright again (z < -0.9). Time is weighted by the sim time
    between samples; a gap longer than ``max_gap`` (a dead or restarted sim, whose clock
    starts again at zero) is not counted as anything."""

    def __init__(self, max_gap: float = 1.0) -> None:
        self.max_gap = max_gap
        self.upright_time = 0.0
        self.total_time = 0.0
        self.stretches: list[float] = []
        self.samples = 0
        self._last: tuple[float, float] | None = None
        self._fallen_since: float | None = None
        self._fallen_elapsed = 0.0

    def add(self, t: float, gz: float) -> None:
        self.samples += 1
        if self._last is not None:
            dt = t - self._last[0]
            if 0.0 < dt <= self.max_gap:
                self.total_time += dt
                if self._last[1] < LEVEL_GRAVITY_Z:
                    self.upright_time += dt
                if self._fallen_since is not None:
                    self._fallen_elapsed += dt
        if self._fallen_since is None and gz > FALLEN_GRAVITY_Z:
            self._fallen_since, self._fallen_elapsed = t, 0.0
        elif self._fallen_since is not None and gz < LEVEL_GRAVITY_Z:
            self.stretches.append(self._fallen_elapsed)
            self._fallen_since = None
        self._last = (t, gz)

    @property
    def fallen_now(self) -> bool:
        return self._fallen_since is not None

    @property
    def upright_fraction(self) -> float:
        return self.upright_time / self.total_time if self.total_time > 0 else math.nan

    @property
    def longest_fallen(self) -> float:
        """Longest fallen stretch so far (sim s), counting one still open."""
        open_stretch = [self._fallen_elapsed] if self._fallen_since is not None else []
        return max([0.0, *self.stretches, *open_stretch])

    @property
    def falls(self) -> int:
        return len(self.stretches) + int(self._fallen_since is not None)


def standing_under_brain_control(active_skill: str | None, decided_skill: str | None,
                                 gz: float, height: float,
                                 height_before: float | None = None) -> bool:
    """The robot is back: upright, the executor runs the skill the brain decided (a HOLD
    decision keeps whatever runs), and in ``stay`` or ``walk`` the trunk is at standing
    height, or (``height_before``: at the fault) no lower than it was then, less 3 cm: a cat
    that was lying may lie again, one that stood or crouched must not be left collapsed."""
    if active_skill is None or decided_skill is None or active_skill in NOT_BRAIN_CONTROL:
        return False
    if decided_skill != "hold" and active_skill != decided_skill:
        return False
    if gz >= LEVEL_GRAVITY_Z:
        return False
    if active_skill not in STANDING_SKILLS:
        return True
    required = STANDING_HEIGHT
    if height_before is not None:
        required = min(required, height_before - HEIGHT_SLACK)
    return height >= required


# --------------------------------------------------------------------------- memory


def read_rss_kb(pid: int) -> int | None:
    """Resident set size of a process (kB) from /proc; None when it is gone."""
    try:
        text = pathlib.Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    return parse_rss_kb(text)


def parse_rss_kb(status_text: str) -> int | None:
    for line in status_text.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return None


@dataclass
class RssSeries:
    """RSS samples of one node process over sim time."""

    node: str
    pid: int
    samples: list[tuple[float, int]] = field(default_factory=list)

    def growth(self, warmup: float, window: float = 0.1) -> dict[str, float]:
        """RSS growth after ``warmup`` sim seconds: median of the last ``window`` fraction of
        the samples over the median of the first (robust to the allocator's ups and downs)."""
        after = [(t, kb) for t, kb in self.samples if t >= warmup]
        if len(after) < 4:
            return {"samples": float(len(after)), "growth": math.nan}
        k = max(2, int(len(after) * window))
        first = float(np.median([kb for _, kb in after[:k]]))
        last = float(np.median([kb for _, kb in after[-k:]]))
        return {"samples": float(len(after)), "rss_start_mb": first / 1024,
                "rss_end_mb": last / 1024, "rss_max_mb": max(kb for _, kb in after) / 1024,
                "growth": (last - first) / first}


# --------------------------------------------------------------------------- fault records


@dataclass
class FaultRecord:
    """What one SIGKILL did. Wall seconds from the kill unless noted; None = never seen."""

    index: int
    node: str
    killed_at_sim: float | None
    active_skill_at_kill: str | None
    height_at_kill: float | None = None
    respawn_wall: float | None = None
    online_wall: float | None = None
    #: skills kill: sim s (the sim's own clock) from the dead executor's last command until
    #: the sim's watchdog engaged damping; the kill came after that command
    damping_sim: float | None = None
    #: sim s from the kill, as the observer's /clock saw it, until damping (reads long by
    #: the observer's few ms of lag behind the sim)
    damping_after_kill_observed_sim: float | None = None
    #: wall s from the node being back online until the first brain decision after it (for a
    #: sim kill: the brain deciding again on the restarted clock)
    decision_after_online_wall: float | None = None
    #: wall s from the respawn until standing under brain control
    recovery_wall: float | None = None
    got_up: bool = False
    #: brain kill: skills the executor ran while the brain was down, and sim s it kept walking
    skills_while_brain_down: list[str] = field(default_factory=list)
    walked_after_brain_death_sim: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: "<wall s after the kill> active <skill>" / "... decided <skill>", in order
    timeline: list[str] = field(default_factory=list)


def _stats(values: Iterable[float | None]) -> dict[str, float]:
    vals = [v for v in values if v is not None]
    if not vals:
        return {"n": 0.0}
    a = np.asarray(vals, dtype=np.float64)
    return {"n": float(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max())}


def summarise_faults(records: Sequence[FaultRecord], audit: CommandAudit,
                     sim_rejections: int, brain_walk_limit: float) -> list[dict[str, object]]:
    """One row per figure: what was measured over how many kills, its limit, pass/fail."""
    rows: list[dict[str, object]] = []

    def row(figure: str, node: str, values: list[float | None], limit: float | None,
            unit: str, expected: int) -> None:
        s = _stats(values)
        missing = expected - int(s["n"])
        ok = missing == 0 and (limit is None or s["n"] == 0
                               or s["max"] <= limit + LIMIT_EPSILON)
        rows.append({"figure": figure, "node": node, "n": int(s["n"]), "missing": missing,
                     "median": s.get("median"), "p95": s.get("p95"), "max": s.get("max"),
                     "limit": limit, "unit": unit, "pass": bool(ok) and expected > 0})

    for node in NODES:
        rec = [r for r in records if r.node == node]
        if not rec:
            continue
        if node == "skills":
            row("sim in damping after the executor's last command", node,
                [r.damping_sim for r in rec], TARGET_DAMPING_SIM_S, "s sim", len(rec))
        row("respawn (process started)", node, [r.respawn_wall for r in rec],
            TARGET_RESPAWN_WALL_S, "s wall", len(rec))
        row(f"kill -> first {FIRST_OUTPUT[node]} of the new process (info)", node,
            [r.online_wall for r in rec], None, "s wall", len(rec))
        row("respawn -> standing under brain control", node,
            [r.recovery_wall for r in rec], TARGET_RECOVERY_WALL_S, "s wall", len(rec))
        if node == "sim":
            row("first brain decision on the restarted clock", node,
                [r.decision_after_online_wall for r in rec], TARGET_DECISION_AFTER_RESTART_S,
                "s wall", len(rec))
        if node == "brain":
            row("walking on after the brain died", node,
                [r.walked_after_brain_death_sim for r in rec], brain_walk_limit, "s sim",
                len(rec))
    rows.append({"figure": "bad motor commands reaching the physics (audit + sim counter)",
                 "node": "all", "n": audit.good + audit.bad_total, "missing": 0,
                 "median": None, "p95": None, "max": float(audit.bad_total + sim_rejections),
                 "limit": 0.0, "unit": "commands",
                 "pass": audit.bad_total == 0 and sim_rejections == 0 and audit.good > 0})
    return rows


def format_table(rows: Sequence[dict[str, object]], columns: Sequence[str]) -> str:
    """A Markdown table of ``rows`` (numbers to 3 significant digits, None as '-')."""

    def cell(v: object) -> str:
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "PASS" if v else "FAIL"
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.3g}"
        return str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def write_json(path: pathlib.Path, payload: dict[str, object]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)

    def default(o: object) -> object:
        if isinstance(o, FaultRecord):
            return asdict(o)
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")

    path.write_text(json.dumps(payload, indent=2, default=default) + "\n")
