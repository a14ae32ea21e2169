"""The brain node's parameters (no rclpy): names, defaults, descriptions, valid values.

A ``petcat_runtime.params.ParameterTable``. ``forced_mode`` and ``decision_period`` can be
changed while the brain runs (``ros2 param set /brain forced_mode PLAYING``); the node
validates a change with ``BrainParams.replaced`` before accepting it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from petcat_brain.brain_core import POLICY_KINDS
from petcat_brain.decision import FIXED_PERIOD_RANGE, STOCHASTIC, parse_decision_period
from petcat_brain.personality import (
    DEFAULT,
    Personality,
    PersonalityError,
    bundled,
    load_personality,
)
from petcat_msgs_py.errors import UnknownIdError
from petcat_msgs_py.types import Mode
from petcat_runtime.params import ConfigError, ParameterTable, param

MODES_OR_EMPTY = ("", *(m.value for m in Mode))


def parse_mode(value: str) -> Mode | None:
    """'' -> None, 'playing' -> Mode.PLAYING; ValueError naming the valid modes otherwise."""
    if not str(value).strip():
        return None
    try:
        return Mode.parse(value)
    except UnknownIdError as exc:
        raise ValueError(f"{exc}; or '' for none") from None


def _mode_name(value: str) -> str:
    mode = parse_mode(value)
    return "" if mode is None else mode.value


@dataclass(frozen=True)
class BrainParams(ParameterTable):
    """Brain node parameters."""

    node_name: ClassVar[str] = "brain"

    seed: int = param(0, "seed of every random stream of the brain (mood, modes, masks, "
                      "goals, periods, random policy)", low=0, high=2**31 - 1)
    attractor_enabled: bool = param(True, "false: no modes and no skill masks (ablation "
                                    "'attractors off'); /petcat/mode is then not published")
    mood_enabled: bool = param(True, "false: mood held at zero (ablation 'no mood')")
    decision_period: str | float = param(
        STOCHASTIC, "'stochastic' (T ~ U(1.5, 4.0) s) or a fixed period in seconds (string "
        f"or number), in [{FIXED_PERIOD_RANGE[0]}, {FIXED_PERIOD_RANGE[1]}]; applies from the "
        "next decision", read_only=False, dynamic_typing=True)
    forced_mode: str = param("", "pin the attractor to a mode (e.g. PLAYING); '' = free",
                             choices=MODES_OR_EMPTY, read_only=False, convert=_mode_name)
    initial_mode: str = param("", "mode at start; '' = sampled from the mood softmax",
                              choices=MODES_OR_EMPTY, convert=_mode_name)
    policy: str = param("auto", "auto: models/brain.zip if it verifies against the manifest, "
                        "else uniform-random (with a warning); trained: fail without it; "
                        "random", choices=POLICY_KINDS)
    mood_rate_hz: float = param(5.0, "rate of /petcat/mood (node clock)", low=1.0, high=10.0)
    personality: str = param(
        DEFAULT, f"a bundled personality ({', '.join(bundled())}) or the path of a YAML file "
        "of your own (keys: petcat_brain/personality.py); paper = the paper's parameters")

    def check(self) -> None:
        try:
            parse_decision_period(self.decision_period)
        except ValueError as exc:
            raise ConfigError(str(exc), "decision_period") from None
        try:
            # Kept: the node runs on the file as it was checked, not as it is later.
            object.__setattr__(self, "_personality", load_personality(self.personality))
        except PersonalityError as exc:
            raise ConfigError(str(exc), "personality") from None
        if not self.attractor_enabled:
            for name in ("forced_mode", "initial_mode"):
                value = getattr(self, name)
                if value:
                    raise ConfigError(
                        f"{name}={value!r}: attractor_enabled is false, so there are no "
                        "modes; restart with attractor_enabled:=true", name)

    @property
    def fixed_period(self) -> float | None:
        """The fixed decision period in seconds; None for stochastic."""
        return parse_decision_period(self.decision_period)

    @property
    def loaded_personality(self) -> Personality:
        """The personality ``check`` validated (loaded now if the table was never checked)."""
        loaded = getattr(self, "_personality", None)
        return loaded if loaded is not None else load_personality(self.personality)

    @property
    def forced(self) -> Mode | None:
        return parse_mode(self.forced_mode)

    @property
    def initial(self) -> Mode | None:
        return parse_mode(self.initial_mode)
