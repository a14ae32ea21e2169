"""The /diagnostics helper (rejection counter, DiagnosticArray build/parse) and the
/petcat/entities MarkerArray codec."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("diagnostic_msgs")

from visualization_msgs.msg import Marker  # noqa: E402

from petcat_msgs_py import topics  # noqa: E402
from petcat_msgs_py.diagnostics import Level, RejectionCounter  # noqa: E402
from petcat_msgs_py.entities import by_tag  # noqa: E402
from petcat_msgs_py.errors import (  # noqa: E402
    ContractError,
    FrameError,
    LayoutError,
    RangeError,
    UnknownIdError,
)
from petcat_msgs_py.ros.diagnostics import (  # noqa: E402
    build_diagnostic_array,
    parse_diagnostic_array,
)
from petcat_msgs_py.ros.entities import decode_entities, encode_entities  # noqa: E402
from petcat_sim import scene  # noqa: E402

CMD = topics.MOTOR_COMMAND


# --------------------------------------------------------------------------- diagnostics


def test_counter_counts_by_topic_and_reason():
    c = RejectionCounter()
    c.record(CMD, "wrong_size", "59 values", now=0.0)
    c.record(CMD, "wrong_size", "61 values", now=0.1)
    c.record_error(topics.GOAL, RangeError("far away"), now=0.2)
    assert c.count(CMD) == 2 and c.count(reason="out_of_range") == 1 and c.total == 3
    assert c.by_reason(CMD) == {"wrong_size": 2}
    kv = dict(c.key_values())
    assert kv[f"rejected/{CMD}/wrong_size"] == "2"
    assert kv["rejected_total"] == "3"
    assert kv["last_rejection"] == f"{topics.GOAL}: far away"


def test_counter_throttles_per_key_and_reports_what_it_suppressed():
    c = RejectionCounter(log_period=1.0)
    assert c.record(CMD, "non_finite", "nan", now=0.0)
    assert "nan" in c.log_line(CMD, "non_finite")
    assert not c.record(CMD, "non_finite", "nan", now=0.5)
    assert not c.record(CMD, "non_finite", "nan", now=0.9)
    assert c.record(CMD, "out_of_range", "kp", now=0.9)  # another reason logs at once
    assert c.record(CMD, "non_finite", "inf", now=1.2)
    line = c.log_line(CMD, "non_finite")
    assert "2 more since the last warning" in line and "4 so far" in line and "inf" in line
    assert "more since" not in c.log_line(CMD, "non_finite")


def test_snapshot_is_independent():
    c = RejectionCounter()
    c.record(CMD, "bad_layout", "x", now=0.0)
    snap = c.snapshot()
    c.record(CMD, "bad_layout", "y", now=0.0)
    assert snap.total == 1 and c.total == 2


def test_diagnostic_array_round_trip():
    c = RejectionCounter()
    c.record(CMD, "joint_names", "RL_tail_joint", now=0.0)
    msg = build_diagnostic_array("petcat_sim: sim", 12.5, Level.WARN, "damping",
                                 {"watchdog_engaged": True, "rtf": 0.99871234, "trips": 3},
                                 c, hardware_id="go1")
    assert msg.header.stamp.sec == 12 and msg.header.stamp.nanosec == 500_000_000
    report = parse_diagnostic_array(msg)["petcat_sim: sim"]
    assert report.level == Level.WARN and report.message == "damping"
    assert report.values["watchdog_engaged"] == "true"
    assert report.values["rtf"] == "0.998712"
    assert report.values["trips"] == "3"
    assert report.rejected(CMD, "joint_names") == 1 and report.rejected(CMD, "nan") == 0
    assert report.rejected_total == 1
    assert report.stamp == pytest.approx(12.5)
    assert msg.status[0].hardware_id == "go1"


def test_parse_rejects_non_diagnostics():
    with pytest.raises(ContractError):
        parse_diagnostic_array(object())


# --------------------------------------------------------------------------- entities


def test_entities_round_trip_the_scene_table():
    msg = encode_entities(scene.ENTITIES, stamp=3.25)
    assert len(msg.markers) == len(scene.ENTITIES)
    m = msg.markers[0]
    assert (m.ns, m.text, m.header.frame_id) == ("couch", "soft,elevated", topics.ODOM_FRAME)
    assert (m.scale.x, m.scale.y, m.scale.z) == pytest.approx((1.6, 0.8, 0.4))
    assert m.color.a == 1.0 and m.color.b == pytest.approx(0.55)
    ball = msg.markers[[e.name for e in scene.ENTITIES].index("ball")]
    assert ball.type == Marker.SPHERE and ball.scale.x == pytest.approx(2 * scene.BALL_RADIUS)
    decoded = decode_entities(msg)
    for got, want in zip(decoded, scene.ENTITIES, strict=True):
        assert got.name == want.name and got.tags == want.tags and got.shape == want.shape
        np.testing.assert_allclose(got.center, want.center)
        np.testing.assert_allclose(got.half_size, want.half_size)
    assert [e.name for e in by_tag(decoded, "soft")] == ["couch", "cat_bed"]
    assert [e.name for e in by_tag(decoded, "warm")] == ["sun_patch"]
    with pytest.raises(UnknownIdError):
        by_tag(decoded, "tasty")


def test_empty_scene_and_deleteall_are_fine():
    assert decode_entities(encode_entities((), 0.0)) == []
    msg = encode_entities(scene.ENTITIES[:2], 0.0)
    msg.markers.insert(0, Marker(action=Marker.DELETEALL))
    assert [e.name for e in decode_entities(msg)] == ["couch", "couch_back"]


def _broken(mutate) -> object:
    msg = encode_entities(scene.ENTITIES[:3], 0.0)
    mutate(msg.markers[1])
    return msg


@pytest.mark.parametrize(
    ("mutate", "error", "needle"),
    [
        (lambda m: setattr(m.header, "frame_id", "map"), FrameError, "odom"),
        (lambda m: setattr(m, "ns", ""), LayoutError, "empty ns"),
        (lambda m: setattr(m, "ns", "couch"), LayoutError, "twice"),
        (lambda m: setattr(m, "text", "soft,fluffy"), UnknownIdError, "fluffy"),
        (lambda m: setattr(m, "text", ""), LayoutError, "no tags"),
        (lambda m: setattr(m, "type", Marker.ARROW), LayoutError, "CUBE or SPHERE"),
        (lambda m: setattr(m, "action", Marker.DELETE), LayoutError, "ADD"),
        (lambda m: setattr(m.pose.position, "x", math.nan), ContractError, "non-finite"),
        (lambda m: setattr(m.scale, "y", 0.0), RangeError, "positive"),
        (lambda m: setattr(m.pose.orientation, "z", 1.0), RangeError, "identity"),
    ],
)
def test_decode_rejects_bad_markers(mutate, error, needle):
    with pytest.raises(error, match=needle):
        decode_entities(_broken(mutate))


def test_decode_rejects_a_non_marker_array():
    with pytest.raises(LayoutError):
        decode_entities(object())


def test_the_brains_default_entities_equal_the_markers_the_sim_publishes() -> None:
    from petcat_brain.decision import default_entities

    decoded = decode_entities(encode_entities(scene.ENTITIES, stamp=0.0))
    plain = default_entities()
    assert [e.name for e in plain] == [e.name for e in decoded]
    for a, b in zip(plain, decoded, strict=True):
        assert a.tags == b.tags and a.shape == b.shape
        assert np.array_equal(a.center, b.center) and np.array_equal(a.half_size, b.half_size)
