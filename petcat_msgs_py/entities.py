"""The tagged scene entities the brain reasons about (plain Python).

An ``Entity`` is a named, tagged, axis-aligned box or sphere in ``odom`` (``topics.ENTITY_TAGS``
names the tags). ``validated_entity`` is the one check of an entity's fields, used by the
decoder of /petcat/entities (``petcat_msgs_py.ros.entities``) and by anything that builds
entities from the scene directly::

    for e in by_tag(entities, "soft"): ...
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py import robot, topics
from petcat_msgs_py.errors import (
    ContractError,
    LayoutError,
    RangeError,
    UnknownIdError,
)
from petcat_msgs_py.types import as_vector

SHAPES = ("box", "sphere")


@dataclass(frozen=True)
class Entity:
    """A tagged thing in the room as the brain sees it (odom frame, metres)."""

    name: str
    tags: tuple[str, ...]
    center: np.ndarray
    half_size: np.ndarray
    shape: str = "box"

    def has_tag(self, tag: str) -> bool:
        return tag in self.tags


def validated_entity(what: str, name: str, tags: Iterable[str], center: object,
                     size: object, shape: str = "box",
                     orientation: object = (1.0, 0.0, 0.0, 0.0)) -> Entity:
    """An ``Entity`` from its fields (``size`` is the full size), or a ContractError subclass
    naming ``what`` and the problem."""
    if not name:
        raise LayoutError(f"{what}: empty name")
    if shape not in SHAPES:
        raise LayoutError(f"{what}: shape {shape!r}; entities are one of {SHAPES}")
    tags = tuple(t.strip() for t in tags if t.strip())
    if not tags:
        raise LayoutError(f"{what}: no tags; expected some of {topics.ENTITY_TAGS}")
    unknown = [t for t in tags if t not in topics.ENTITY_TAGS]
    if unknown:
        raise UnknownIdError(
            f"{what}: unknown tags {unknown}; valid tags are {list(topics.ENTITY_TAGS)}"
        )
    center = as_vector(center, 3, f"{what} position")
    quat = as_vector(orientation, 4, f"{what} orientation")
    size = as_vector(size, 3, f"{what} scale")
    if not np.allclose(quat, (1.0, 0.0, 0.0, 0.0), atol=1e-6):
        raise RangeError(f"{what}: entities are axis-aligned; orientation must be identity")
    if np.any(size <= 0.0):
        raise RangeError(f"{what}: scale {size.tolist()} must be positive")
    limit = robot.MAX_GOAL_DISTANCE
    if np.abs(center).max() > limit or size.max() > 2.0 * limit:
        raise RangeError(f"{what}: position {center.tolist()} or scale {size.tolist()} "
                         f"is beyond {limit:g} m: not a thing in the room")
    center.setflags(write=False)
    half = size / 2.0
    half.setflags(write=False)
    return Entity(str(name), tags, center, half, shape)


def entity_of(thing: object) -> Entity:
    """The ``Entity`` of an object with ``name, tags, center, half_size`` and optional
    ``shape`` (e.g. ``petcat_sim.scene.ENTITIES``): what its marker decodes to."""
    size = 2.0 * np.asarray(thing.half_size, dtype=np.float64)
    return validated_entity(f"entity {thing.name!r}", thing.name, thing.tags, thing.center,
                            size, getattr(thing, "shape", "box"))


def by_tag(entities: Iterable[Entity], tag: str) -> list[Entity]:
    """The entities carrying ``tag``."""
    if tag not in topics.ENTITY_TAGS:
        raise UnknownIdError(f"unknown tag {tag!r}; valid tags are {list(topics.ENTITY_TAGS)}")
    return [e for e in entities if e.has_tag(tag)]


__all__ = ["ContractError", "Entity", "by_tag", "entity_of", "validated_entity"]
