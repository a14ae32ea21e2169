"""petcat_runtime.params (the one parameter-table implementation) and the descriptors
petcat_runtime.ros_params builds from it."""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from petcat_brain.params import BrainParams
from petcat_runtime.params import ConfigError
from petcat_sim.runner import SimConfig
from petcat_skills.params import ExecutorConfig


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"seed": True}, r"seed = True must be an integer"),
        ({"seed": 2**31}, r"seed = 2147483648 is outside \[0, 2147483647\]"),
        ({"viewer": 1}, r"viewer = 1 must be true or false"),
        ({"real_time_factor": "fast"}, r"real_time_factor = 'fast' must be a number"),
        ({"real_time_factor": -math.inf}, r"real_time_factor = -inf must be finite"),
        ({"scene": 3}, r"scene = 3 must be a string"),
        ({"sceen": "flat", "seed": 1}, r"unknown petcat_sim parameters \['sceen'\]; valid: "
         r"\['clock_mode'"),
    ],
)
def test_each_value_is_checked_with_a_message_naming_it(values, needle):
    with pytest.raises(ConfigError, match=needle) as info:
        SimConfig.from_values(values)
    assert info.value.parameter == next(iter(values))


def test_numbers_are_normalised_and_ros_typing_is_stricter():
    config = SimConfig.from_values({"state_rate_hz": np.int64(100), "seed": np.int32(3)})
    assert type(config.state_rate_hz) is float and config.state_rate_hz == 100.0
    assert type(config.seed) is int and config.seed == 3
    with pytest.raises(ConfigError, match="floating-point"):
        SimConfig.from_values({"state_rate_hz": 100}, ros_types=True)
    with pytest.raises(ConfigError, match=r"^sim\.state_rate_hz = 0\.5 is outside") as info:
        SimConfig.from_values({"state_rate_hz": 0.5}, scope="sim")
    assert info.value.parameter == "sim.state_rate_hz"
    with pytest.raises(FrozenInstanceError):
        config.seed = 4


def test_brain_modes_are_canonical_and_runtime_changes_revalidate_the_table():
    params = BrainParams.from_values({"forced_mode": " playing ", "decision_period": 2})
    assert params.forced_mode == "PLAYING" and params.fixed_period == 2.0
    assert params.replaced({"forced_mode": ""}).forced is None
    assert params.replaced({"decision_period": "stochastic"}).fixed_period is None
    with pytest.raises(ConfigError, match="attractor_enabled is false"):
        BrainParams.from_values({"attractor_enabled": False, "initial_mode": "RESTING"})
    with pytest.raises(ConfigError, match=r"decision_period 0\.001 s is outside"):
        params.replaced({"decision_period": 0.001})
    assert params.forced_mode == "PLAYING"  # a refused change leaves the table as it was


def test_specs_carry_what_the_descriptors_need():
    assert SimConfig.names()[:2] == ("clock_mode", "state_rate_hz")
    rate = SimConfig.spec("state_rate_hz")
    assert (rate.low, rate.high, rate.read_only, rate.type_name) == (1.0, 250.0, True, "float")
    period = BrainParams.spec("decision_period")
    assert not period.read_only and period.dynamic_typing
    assert period.type_name == "string or number"
    assert BrainParams.spec("forced_mode").valid_values().startswith("one of: '', RESTING")
    assert ExecutorConfig.spec("stale_timeout").valid_values() == "range [0.02, 1]"


def test_ros_descriptors_are_built_from_the_specs():
    pytest.importorskip("rclpy")
    from rcl_interfaces.msg import ParameterType

    from petcat_runtime.ros_params import descriptor

    d = descriptor(SimConfig.spec("state_rate_hz"))
    assert d.type == ParameterType.PARAMETER_DOUBLE and d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
        1.0, 250.0)
    assert "rate (sim time)" in d.description
    d = descriptor(SimConfig.spec("seed"))
    assert d.type == ParameterType.PARAMETER_INTEGER and d.integer_range[0].to_value == 2**31 - 1
    d = descriptor(SimConfig.spec("clock_mode"))
    assert d.type == ParameterType.PARAMETER_STRING
    assert d.additional_constraints == "one of: realtime, lockstep"
    d = descriptor(BrainParams.spec("decision_period"))
    assert d.dynamic_typing and not d.read_only
    assert descriptor(BrainParams.spec("forced_mode")).read_only is False
