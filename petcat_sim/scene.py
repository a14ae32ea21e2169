"""The living room the cat lives in, and the tagged entities the brain knows about.

The room is 6 x 6 m (walls at +-3 m) with a couch (elevated + soft), a cat bed (soft), a
sunny patch under the window (warm), a food bowl (food) and a ball that rolls when bumped
(play). Entities are
described once here; the MJCF and the /petcat/entities markers are both made from this
table, so the brain's knowledge of the room can never drift from the physics.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from petcat_sim import go1_model

ROOM_HALF = 3.0
WALL_HEIGHT = 0.5
WALL_THICKNESS = 0.05
BALL_RADIUS = 0.06
BALL_MASS = 0.08
BALL_START = (1.2, 0.6, BALL_RADIUS)


@dataclass(frozen=True)
class Entity:
    """A tagged thing in the room. ``half_size`` is a box half-extent (sphere: radius x 3)."""

    name: str
    tags: tuple[str, ...]
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    shape: str = "box"  # "box" or "sphere"
    rgba: str = "0.5 0.5 0.5 1"
    collides: bool = True
    soft: bool = False


# Soft surfaces give way like a cushion (MuJoCo solref: time constant 0.04 s, damping 0.9).
SOFT_SOLREF = "0.04 0.9"

ENTITIES: tuple[Entity, ...] = (
    Entity("couch", ("soft", "elevated"), (-2.1, 2.3, 0.2), (0.8, 0.4, 0.2),
           rgba="0.30 0.35 0.55 1", soft=True),
    Entity("couch_back", ("obstacle",), (-2.1, 2.8, 0.4), (0.8, 0.1, 0.4),
           rgba="0.26 0.30 0.50 1"),
    # The cat bed is a flat pad that does not collide: the walk was trained on a flat floor,
    # and stepping up onto an 8 cm cushion tripped it (a fall in 12 of 24 seeded walk-on,
    # nap, walk-off trials; two falls in one house_cat hour on the graph).
    Entity("cat_bed", ("soft",), (2.2, 2.2, 0.005), (0.35, 0.35, 0.005),
           rgba="0.75 0.30 0.35 1", collides=False),
    Entity("sun_patch", ("warm",), (2.1, -2.1, 0.001), (0.6, 0.7, 0.001),
           rgba="1.0 0.9 0.4 0.45", collides=False),
    # The food bowl is flat and does not collide: the cat stands over it to eat, and the
    # physics every skill and the brain were trained in is unchanged by it.
    Entity("food_bowl", ("food",), (-2.0, -2.0, 0.03), (0.12, 0.12, 0.03),
           rgba="0.85 0.85 0.9 1", collides=False),
    Entity("ball", ("play",), BALL_START, (BALL_RADIUS,) * 3, shape="sphere",
           rgba="0.9 0.1 0.1 1"),
    Entity("wall_north", ("obstacle",), (0.0, ROOM_HALF, WALL_HEIGHT / 2),
           (ROOM_HALF, WALL_THICKNESS, WALL_HEIGHT / 2), rgba="0.85 0.82 0.75 1"),
    Entity("wall_south", ("obstacle",), (0.0, -ROOM_HALF, WALL_HEIGHT / 2),
           (ROOM_HALF, WALL_THICKNESS, WALL_HEIGHT / 2), rgba="0.85 0.82 0.75 1"),
    Entity("wall_east", ("obstacle",), (ROOM_HALF, 0.0, WALL_HEIGHT / 2),
           (WALL_THICKNESS, ROOM_HALF, WALL_HEIGHT / 2), rgba="0.85 0.82 0.75 1"),
    Entity("wall_west", ("obstacle",), (-ROOM_HALF, 0.0, WALL_HEIGHT / 2),
           (WALL_THICKNESS, ROOM_HALF, WALL_HEIGHT / 2), rgba="0.85 0.82 0.75 1"),
)

ENTITY_BY_NAME = {e.name: e for e in ENTITIES}
BALL_BODY = "ball"


def _static_geom(e: Entity) -> str:
    contact = 'contype="1" conaffinity="0"' if e.collides else 'contype="0" conaffinity="0"'
    soft = f' solref="{SOFT_SOLREF}"' if e.soft else ""
    size = " ".join(str(s) for s in e.half_size)
    pos = " ".join(str(c) for c in e.center)
    # Each static thing gets its own (fixed) body: MuJoCo's broadphase bounds bodies, and a
    # geom left in the world body shares the infinite floor plane's bound, so it would be
    # tested against every robot geom every step (measured: 1.7x slower stepping).
    return (
        f'<body name="{e.name}" pos="{pos}"><geom name="{e.name}" type="{e.shape}" '
        f'size="{size}" rgba="{e.rgba}" {contact}{soft}/></body>'
    )


def _ball(e: Entity) -> str:
    pos = " ".join(str(c) for c in e.center)
    # condim 6 adds rolling friction so a bumped ball rolls, slows and stops like a real one.
    return f"""
<body name="{BALL_BODY}" pos="{pos}">
  <freejoint name="ball"/>
  <geom name="ball" type="sphere" size="{BALL_RADIUS}" mass="{BALL_MASS}" rgba="{e.rgba}"
        condim="6" friction="0.8 0.005 0.002" contype="1" conaffinity="1"/>
</body>"""


def _room_visuals() -> str:
    """Window pane on the east wall above the sun patch (visual only)."""
    return """
<geom name="window" type="box" size="0.02 0.6 0.25" pos="2.97 -2.1 1.0"
      rgba="0.7 0.85 1.0 0.6" contype="0" conaffinity="0"/>
<light name="sun" pos="2.9 -2.1 2.0" dir="-0.5 0 -1" diffuse="0.6 0.55 0.4" castshadow="false"/>"""


def build_mjcf(scene: str = "living_room") -> str:
    """MJCF text of the Go1 in ``scene``: "living_room" or "flat" (floor only)."""
    if scene not in ("living_room", "flat"):
        raise ValueError(f"unknown scene {scene!r}; use 'living_room' or 'flat'")
    statics, ball, extras = "", "", ""
    if scene == "living_room":
        statics = "\n".join(_static_geom(e) for e in ENTITIES if e.name != BALL_BODY)
        ball = _ball(ENTITY_BY_NAME[BALL_BODY])
        extras = _room_visuals()
    return f"""
<mujoco model="petcat_go1_{scene}">
  <compiler angle="radian" autolimits="true"/>
  {go1_model.OPTION}
  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.62 0.48 0.34"
             rgb2="0.56 0.42 0.30" width="256" height="256"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="8 8" reflectance="0"/>
  </asset>
  <default>{go1_model.go1_defaults()}</default>
  <worldbody>
    <light name="ceiling" pos="0 0 3" dir="0 0 -1" diffuse="0.8 0.8 0.8" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.01" material="floor_mat" contype="1"
          conaffinity="0" condim="3" friction="0.6 0.005 0.0001" solimp="0.9 0.95 0.001 0.5 2"/>
    <camera name="overview" pos="0 -4.2 3.4" xyaxes="1 0 0 0 0.63 0.78"/>
    {statics}
    {extras}
    {go1_model.go1_body()}
    {ball}
  </worldbody>
  {go1_model.go1_actuators_and_sensors()}
</mujoco>"""


def load_model(scene: str = "living_room") -> mujoco.MjModel:
    """Compile the Go1 in ``scene`` into an MjModel."""
    return mujoco.MjModel.from_xml_string(build_mjcf(scene))
