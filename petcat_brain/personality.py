"""Personalities: the brain's parameter sets, one YAML file each (no rclpy).

A personality sets how the mode attractor and the mood behave: how strongly a mode holds
once the cat is in it (``mode_persistence``: the current mode's logit at a check grows with
log(1 + time in mode / min dwell)), the minimum dwell, the softmax temperature, the range of
the decision period, and the mood process (time constant, spread, long-run mean per
dimension), how it takes to people, which cat postures replace the brain's skills in which
mode (``postures``), where it goes to rest and to watch (``spot_choice_m``,
``watch_in_place``), and its homeostatic drives (``drives``: fatigue and naps, hunger and
meals at the food bowl; ``petcat_brain.drives``). ``paper`` is exactly the paper's
parameters, and the default. The bundled ones live in ``petcat_brain/personalities/``; a
user's own is any YAML file with the same keys::

    name: sleepy
    description: naps a lot
    mode_persistence: 3.0
    min_dwell_s: 20.0
    temperature: 0.8
    decision_period_s: [3.0, 8.0]
    mood: {time_constant: 300.0, stationary_std: 0.3, mean: [-0.4, 0.0, 0.2, 0.0, 0.3, 0.0]}
    touch_response: 1.0
    approach_person: true
    walk_to_rest: true
    spot_choice_m: 1.0
    watch_in_place: true
    postures: {OBSERVING: {stay: sit, walk: sit}, GROOMING: {stay: groom}}
    drives: {fatigue_awake_s: 1800, fatigue_rest_s: 900, fatigue_mood: 0.3,
             hungry_after_s: 3600, meal_s: 90}

``load_personality("house_cat")`` or ``load_personality("path/to/sleepy.yaml")``; a bad file
raises ``PersonalityError`` naming the file, the key and what is valid.
"""

from __future__ import annotations

import functools
import pathlib
from dataclasses import dataclass, field, fields

import numpy as np
import yaml

from petcat_brain.attractor import MIN_DWELL_S, TEMPERATURE
from petcat_brain.decision import PERIOD_HIGH_S, PERIOD_LOW_S, SPOT_CHOICE_M
from petcat_brain.drives import DriveParams
from petcat_brain.mood import MOOD_DIM, MoodParams
from petcat_msgs_py.types import Mode, SkillId

BUNDLED_DIR = pathlib.Path(__file__).resolve().parent / "personalities"
DEFAULT = "paper"


class PersonalityError(ValueError):
    """A personality that cannot be loaded: names the file, the key and the fix."""


@dataclass(frozen=True)
class Personality:
    name: str = DEFAULT
    description: str = "the paper's parameters, exactly (the default)"
    mode_persistence: float = 0.0
    """>= 0; how much longer a mode holds the longer it has held (0: the paper)"""
    min_dwell_s: float = MIN_DWELL_S
    """a check may leave a mode only after this long in it, seconds"""
    temperature: float = TEMPERATURE
    """> 0; of the mode softmax"""
    decision_period_s: tuple[float, float] = (PERIOD_LOW_S, PERIOD_HIGH_S)
    """T ~ U(low, high) between brain decisions, seconds"""
    mood: MoodParams = field(default_factory=MoodParams)
    touch_response: float = 0.0
    """>= 0; how far a touch (/petcat/touch, intensity 1) moves the mood: sociability and
    comfort up, energy and alertness down, by this times TOUCH_MOOD (0: touches ignored)"""
    approach_person: bool = False
    """while the mood's sociability is above 0, the goals of OBSERVING and EXPLORING (a
    vantage spot, a waypoint) and of RESTING and GROOMING (a comfort spot) become a spot
    beside the person (/petcat/person): it comes over (in RESTING and GROOMING, which
    block walk, once per visit before it settles), and naps by its person"""
    walk_to_rest: bool = False
    """RESTING begun away from a comfort spot (bed, couch, sunny patch) first walks there,
    whatever the policy proposes, then rests as usual (the paper blocks walk in RESTING)"""
    postures: tuple[tuple[str, str, str], ...] = ()
    """(mode, brain skill, posture): in that mode a dispatch of that skill becomes the
    posture, e.g. (RESTING, stay, sit); for ``walk``, only a walk to a goal the cat has
    already reached (it settles there rather than standing about). Empty: as the brain
    chose (the paper's cat never sits or grooms)"""
    spot_choice_m: float = SPOT_CHOICE_M
    """> 0; a comfort or vantage spot d metres farther than the nearest is chosen with
    relative weight exp(-d / spot_choice_m): small, the cat keeps to its nearest spot"""
    watch_in_place: bool = False
    """OBSERVING watches from where the cat is when the visit begins instead of walking to
    a vantage spot (the sunny patch, the couch): a walk there is a posture at once"""
    drives: DriveParams = field(default_factory=DriveParams)
    """fatigue, hunger and grooming after meals (``petcat_brain.drives``); off by default"""

    @functools.cached_property
    def posture_map(self) -> dict[tuple[Mode, SkillId], SkillId]:
        return {(Mode(m), SkillId[s.upper()]): SkillId[t.upper()] for m, s, t in self.postures}


BOUNDS = {"mode_persistence": (0.0, 20.0), "min_dwell_s": (0.0, 3600.0),
          "temperature": (0.05, 10.0), "touch_response": (0.0, 5.0),
          "spot_choice_m": (0.05, 20.0)}
MOOD_KEYS = {"time_constant", "stationary_std", "mean"}
#: Brain skills a posture may replace (walk only once its goal is reached, so the cat still
#: goes where the brain sends it), and the skills that may replace them (eat happens at the
#: bowl only).
POSTURE_SOURCES = ("walk", "crouch", "lie_belly", "stay")
POSTURE_TARGETS = ("crouch", "lie_belly", "stay", "sit", "groom")
DRIVE_BOUNDS = {"hungry_after_s": (0.0, 86400.0), "meal_s": (1.0, 3600.0),
                "groom_after_meal_s": (0.0, 3600.0), "fatigue_awake_s": (0.0, 86400.0),
                "fatigue_rest_s": (1.0, 86400.0), "fatigue_mood": (0.0, 2.0),
                "hunger_mood": (0.0, 2.0), "nap_fatigue": (0.0, 1.0), "sleep_fatigue": (0.0, 1.0),
                "wake_fatigue": (0.0, 1.0)}


def bundled() -> list[str]:
    """Names of the personalities that come with the project."""
    return sorted(p.stem for p in BUNDLED_DIR.glob("*.yaml"))


def _path_of(name_or_path: str) -> pathlib.Path:
    if name_or_path in bundled():
        return BUNDLED_DIR / f"{name_or_path}.yaml"
    path = pathlib.Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return path
    raise PersonalityError(f"personality {name_or_path!r}: not one of {bundled()} and not a "
                           "YAML file; give a bundled name or the path of your own file "
                           "(keys: see petcat_brain/personality.py)")


def _number(where: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not np.isfinite(value):
        raise PersonalityError(f"{where}: {key} = {value!r} is not a finite number")
    return float(value)


def _mood(where: str, raw: object) -> MoodParams:
    if not isinstance(raw, dict):
        raise PersonalityError(f"{where}: mood must be a mapping with keys {sorted(MOOD_KEYS)}")
    unknown = sorted(set(raw) - MOOD_KEYS)
    if unknown:
        raise PersonalityError(f"{where}: unknown mood key(s) {unknown}; valid: "
                               f"{sorted(MOOD_KEYS)}")
    values = {}
    for key, value in raw.items():
        if isinstance(value, list):
            if len(value) != MOOD_DIM:
                raise PersonalityError(f"{where}: mood.{key} has {len(value)} values; give "
                                       f"one number or {MOOD_DIM} (one per mood dimension)")
            values[key] = tuple(_number(where, f"mood.{key}", v) for v in value)
        else:
            values[key] = _number(where, f"mood.{key}", value)
    params = MoodParams(**values)
    try:
        params.vectors()
    except ValueError as exc:
        raise PersonalityError(f"{where}: {exc}") from None
    return params


def _postures(where: str, raw: object) -> tuple[tuple[str, str, str], ...]:
    modes = [m.value for m in Mode]
    if not isinstance(raw, dict):
        raise PersonalityError(f"{where}: postures must map a mode to {{skill: posture}}, e.g. "
                               "{RESTING: {stay: sit}}")
    out = []
    for mode, table in raw.items():
        if mode not in modes:
            raise PersonalityError(f"{where}: postures: unknown mode {mode!r}; valid: {modes}")
        if not isinstance(table, dict):
            raise PersonalityError(f"{where}: postures.{mode} must map a skill to a posture")
        for skill, posture in table.items():
            if skill not in POSTURE_SOURCES:
                raise PersonalityError(f"{where}: postures.{mode}: {skill!r} cannot be "
                                       f"replaced; valid: {list(POSTURE_SOURCES)}")
            if posture not in POSTURE_TARGETS:
                raise PersonalityError(f"{where}: postures.{mode}.{skill} = {posture!r}; "
                                       f"valid: {list(POSTURE_TARGETS)}")
            out.append((mode, skill, posture))
    return tuple(out)


def _drives(where: str, raw: object) -> DriveParams:
    if not isinstance(raw, dict):
        raise PersonalityError(f"{where}: drives must be a mapping with keys "
                               f"{sorted([*DRIVE_BOUNDS, 'initial_hunger'])}")
    unknown = sorted(set(raw) - set(DRIVE_BOUNDS) - {"initial_hunger"})
    if unknown:
        raise PersonalityError(f"{where}: unknown drives key(s) {unknown}; valid: "
                               f"{sorted([*DRIVE_BOUNDS, 'initial_hunger'])}")
    values: dict[str, object] = {}
    for key, (low, high) in DRIVE_BOUNDS.items():
        if key in raw:
            values[key] = _bounded(where, f"drives.{key}", raw[key], low, high)
    if "initial_hunger" in raw:
        values["initial_hunger"] = _pair(where, "drives.initial_hunger", raw["initial_hunger"],
                                         0.0, 1.0)
    params = DriveParams(**values)
    if params.sleep_fatigue < params.nap_fatigue:
        raise PersonalityError(f"{where}: drives.sleep_fatigue = {params.sleep_fatigue:g} is "
                               f"below nap_fatigue = {params.nap_fatigue:g}; an exhausted cat "
                               "must be tired enough to nap")
    return params


def _bounded(where: str, key: str, value: object, low: float, high: float) -> float:
    number = _number(where, key, value)
    if not low <= number <= high:
        raise PersonalityError(f"{where}: {key} = {number:g} is outside [{low:g}, {high:g}]")
    return number


def _pair(where: str, key: str, value: object, low: float, high: float
          ) -> tuple[float, float]:
    """[a, b] with low <= a <= b <= high."""
    if not isinstance(value, list) or len(value) != 2:
        raise PersonalityError(f"{where}: {key} must be [low, high]")
    a, b = (_number(where, key, v) for v in value)
    if not low <= a <= b <= high:
        raise PersonalityError(f"{where}: {key} = [{a:g}, {b:g}] needs {low:g} <= low <= "
                               f"high <= {high:g}")
    return a, b


def parse_personality(raw: object, where: str) -> Personality:
    """A ``Personality`` from a parsed YAML mapping (``where`` names it in errors)."""
    if not isinstance(raw, dict):
        raise PersonalityError(f"{where}: expected a mapping of personality keys")
    valid = {f.name for f in fields(Personality)}
    unknown = sorted(set(raw) - valid)
    if unknown:
        raise PersonalityError(f"{where}: unknown key(s) {unknown}; valid: {sorted(valid)}")
    if not isinstance(raw.get("name"), str) or not raw["name"].strip():
        raise PersonalityError(f"{where}: 'name' (a non-empty string) is required")
    values: dict[str, object] = {"name": raw["name"].strip(),
                                 "description": str(raw.get("description", ""))}
    for key, (low, high) in BOUNDS.items():  # (temperature's low bound is above 0)
        if key in raw:
            values[key] = _bounded(where, key, raw[key], low, high)
    if "decision_period_s" in raw:
        values["decision_period_s"] = _pair(where, "decision_period_s (seconds)",
                                            raw["decision_period_s"], 0.05, 60.0)
    if "mood" in raw:
        values["mood"] = _mood(where, raw["mood"])
    if "postures" in raw:
        values["postures"] = _postures(where, raw["postures"])
    if "drives" in raw:
        values["drives"] = _drives(where, raw["drives"])
    for key in ("approach_person", "walk_to_rest", "watch_in_place"):
        if key in raw:
            if not isinstance(raw[key], bool):
                raise PersonalityError(f"{where}: {key} = {raw[key]!r} must be true or false")
            values[key] = raw[key]
    return Personality(**values)


def load_personality(name_or_path: str = DEFAULT) -> Personality:
    """A bundled personality by name, or a user's YAML file by path."""
    path = _path_of(str(name_or_path))
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise PersonalityError(f"{path}: not readable YAML ({exc})") from None
    return parse_personality(raw, str(path))


def personality_names(text: str) -> tuple[str, ...]:
    """``"paper, house_cat"`` -> ("paper", "house_cat") (a command line's list; each name is
    checked when it is loaded)."""
    return tuple(name.strip() for name in text.split(",") if name.strip())
