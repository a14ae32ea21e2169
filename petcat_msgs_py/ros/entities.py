"""The tagged scene entities on /petcat/entities (visualization_msgs/MarkerArray, latched).

One marker per entity, in ``odom``: ``ns`` is the entity name, ``text`` its comma-joined tags
(``topics.ENTITY_TAGS``), the pose its centre, ``scale`` its full size (twice the half size)
and the colour its display colour. RViz draws it as is; the brain decodes it back into
``Entity`` records (``petcat_msgs_py.entities``)::

    msg = encode_entities(petcat_sim.scene.ENTITIES, stamp=0.0)
    for e in decode_entities(msg):
        if e.has_tag("soft"): ...
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from visualization_msgs.msg import Marker, MarkerArray

from petcat_msgs_py import topics
from petcat_msgs_py.entities import Entity, validated_entity
from petcat_msgs_py.errors import FrameError, LayoutError
from petcat_msgs_py.ros.codec import stamp_to_msg

_SHAPES = {"box": Marker.CUBE, "sphere": Marker.SPHERE}
_SHAPE_NAMES = {v: k for k, v in _SHAPES.items()}


def _rgba(value: object) -> tuple[float, float, float, float]:
    parts = value.split() if isinstance(value, str) else list(value)
    r, g, b, a = (float(p) for p in parts)
    return r, g, b, a


def encode_entities(entities: Iterable[object], stamp: float) -> MarkerArray:
    """Markers for objects with ``name, tags, center, half_size`` and optional ``shape``
    ("box" | "sphere") and ``rgba`` ("r g b a" or a 4-sequence), e.g. petcat_sim.scene.ENTITIES.
    An empty iterable gives an empty array (a scene without entities)."""
    out = MarkerArray()
    t = stamp_to_msg(stamp)
    for i, e in enumerate(entities):
        m = Marker()
        m.header.frame_id = topics.ODOM_FRAME
        m.header.stamp = t
        m.ns = e.name
        m.id = i
        m.type = _SHAPES[getattr(e, "shape", "box")]
        m.action = Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in e.center)
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = (2.0 * float(h) for h in e.half_size)
        m.color.r, m.color.g, m.color.b, m.color.a = _rgba(getattr(e, "rgba", "0.5 0.5 0.5 1"))
        m.text = ",".join(e.tags)
        out.markers.append(m)
    return out


def decode_entities(msg: object) -> list[Entity]:
    """MarkerArray -> entities; raises a ContractError subclass naming the bad marker.

    DELETEALL markers (RViz's "clear first" idiom) are skipped."""
    try:
        markers: Sequence[object] = list(msg.markers)
    except (AttributeError, TypeError):
        raise LayoutError("entities: not a visualization_msgs/MarkerArray") from None
    out: list[Entity] = []
    seen: set[str] = set()
    for k, m in enumerate(markers):
        try:
            action, frame, name = m.action, m.header.frame_id, str(m.ns)
            mtype, scale, text = m.type, m.scale, m.text
            pos, ori = m.pose.position, m.pose.orientation
        except AttributeError:
            raise LayoutError(f"entities: marker {k} is not a visualization_msgs/Marker") from None
        if action == Marker.DELETEALL:
            continue
        what = f"entities: marker {k} ({name!r})"
        if action != Marker.ADD:
            raise LayoutError(f"{what}: action {action}, expected ADD ({Marker.ADD})")
        if frame != topics.ODOM_FRAME:
            raise FrameError(f"{what}: frame_id {frame!r}, expected {topics.ODOM_FRAME!r}")
        if not name:
            raise LayoutError(f"{what}: empty ns; the entity name goes in ns")
        if name in seen:
            raise LayoutError(f"{what}: entity name {name!r} appears twice")
        seen.add(name)
        if mtype not in _SHAPE_NAMES:
            raise LayoutError(f"{what}: marker type {mtype}; entities are CUBE or SPHERE")
        try:
            fields = ([pos.x, pos.y, pos.z], [scale.x, scale.y, scale.z],
                      [ori.w, ori.x, ori.y, ori.z])
        except AttributeError:
            raise LayoutError(f"{what}: pose or scale is malformed") from None
        out.append(validated_entity(what, name, str(text).split(","), fields[0], fields[1],
                                    _SHAPE_NAMES[mtype], orientation=fields[2]))
    return out


__all__ = ["decode_entities", "encode_entities"]
