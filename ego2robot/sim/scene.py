"""The synthetic tabletop scene as MJCF: room, table, objects, a person's arms, a head camera.

World frame: z up, x forward from the seated person, y to their left; metres. Every
moving thing (objects, arm bones) is a mocap body, posed kinematically per frame; nothing
is simulated. The person's geoms sit in geom group 1 so the clean plate is the same render
with that group hidden; lights cast no shadows and nothing reflects, so hiding the person
changes no pixel outside their silhouette.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ego2robot.sim import human_hand, textures

TABLE_TOP_Z = 0.75
TABLE_X = (0.22, 1.02)
TABLE_Y = (-0.65, 0.65)
PERSON_GROUP = 1
UPPER_ARM = (0.31, 0.042)  # length, radius (m)
FOREARM = (0.29, 0.032)
PALM_HALF = (0.048, 0.042, 0.013)
PALM_CENTRE = (0.045, -0.004)  # right hand, hand frame x and y
SKIN = (0.87, 0.67, 0.55)


@dataclass(frozen=True)
class SceneObject:
    """A rigid object on the table. ``half_height`` is the centre's height above its base."""

    name: str
    geom: str  # box | cylinder | sphere
    size: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    half_height: float
    graspable: bool
    width: float  # extent across the jaws when grasped (m)


OBJECTS: tuple[SceneObject, ...] = (
    SceneObject("red cube", "box", (0.0225, 0.0225, 0.0225), (0.82, 0.10, 0.08, 1), 0.0225, True, 0.045),
    SceneObject("blue cube", "box", (0.02, 0.02, 0.02), (0.12, 0.25, 0.80, 1), 0.02, True, 0.04),
    SceneObject("green cylinder", "cylinder", (0.021, 0.035), (0.15, 0.62, 0.22, 1), 0.035, True, 0.042),
    SceneObject("yellow ball", "sphere", (0.024,), (0.95, 0.80, 0.10, 1), 0.024, True, 0.048),
    SceneObject("plate", "cylinder", (0.085, 0.006), (0.93, 0.93, 0.90, 1), 0.006, False, 0.0),
    SceneObject("tray", "box", (0.09, 0.07, 0.006), (0.25, 0.25, 0.28, 1), 0.006, False, 0.0),
)


def object_body(name: str) -> str:
    return "obj_" + name.replace(" ", "_")


def bone_body(side: str, child: int) -> str:
    return f"{side}_bone_{child}"


def _geom(kind: str, size, rgba, group: int) -> str:
    size_text = " ".join(f"{s:.5f}" for s in size)
    rgba_text = " ".join(f"{c:.3f}" for c in rgba)
    return f'<geom type="{kind}" size="{size_text}" rgba="{rgba_text}" group="{group}" contype="0" conaffinity="0"/>'


def _arm_bodies(side: str, sleeve_rgba) -> list[str]:
    skin = (*SKIN, 1.0)
    bodies = [
        f'<body name="{side}_upper_arm" mocap="true">{_geom("capsule", (UPPER_ARM[1], UPPER_ARM[0] / 2), sleeve_rgba, PERSON_GROUP)}</body>',
        f'<body name="{side}_forearm" mocap="true">{_geom("capsule", (FOREARM[1], FOREARM[0] / 2), skin, PERSON_GROUP)}</body>',
        f'<body name="{side}_palm" mocap="true">{_geom("box", PALM_HALF, skin, PERSON_GROUP)}</body>',
    ]
    rest = human_hand.hand_keypoints(0.0, "right")
    for parent, child in human_hand.BONES:
        half = np.linalg.norm(rest[child] - rest[parent]) / 2
        geom = _geom("capsule", (human_hand.bone_radius(child), half), skin, PERSON_GROUP)
        bodies.append(f'<body name="{bone_body(side, child)}" mocap="true">{geom}</body>')
    return bodies


def build_scene(
    sides: tuple[str, ...],
    width: int,
    height: int,
    fovy_deg: float,
    rng: np.random.Generator,
) -> tuple[str, dict[str, bytes]]:
    """MJCF text and its texture assets for a scene with the arms of ``sides``."""
    assets = {"wood.png": textures.wood(rng), "tiles.png": textures.tiles(rng), "plaster.png": textures.plaster(rng)}
    sleeve = (*rng.uniform([0.05, 0.05, 0.1], [0.5, 0.5, 0.7]), 1.0)
    table_cx, table_cy = np.mean(TABLE_X), np.mean(TABLE_Y)
    table_hx, table_hy = np.ptp(TABLE_X) / 2, np.ptp(TABLE_Y) / 2
    leg = _geom("box", (0.025, 0.025, TABLE_TOP_Z / 2 - 0.02), (0.30, 0.22, 0.16, 1), 0)
    legs = "".join(
        f'<body pos="{table_cx + sx * (table_hx - 0.05):.3f} {table_cy + sy * (table_hy - 0.05):.3f} {TABLE_TOP_Z / 2 - 0.02:.3f}">{leg}</body>'
        for sx in (-1, 1)
        for sy in (-1, 1)
    )
    objects = "".join(
        f'<body name="{object_body(o.name)}" mocap="true">{_geom(o.geom, o.size, o.rgba, 0)}</body>' for o in OBJECTS
    )
    arms = "".join("".join(_arm_bodies(side, sleeve)) for side in sides)
    xml = f"""
<mujoco model="ego2robot_synthetic">
  <statistic extent="2" center="0.5 0 0.8"/>
  <visual>
    <global offwidth="{width}" offheight="{height}"/>
    <quality offsamples="0"/>
    <headlight ambient="0.38 0.38 0.38" diffuse="0 0 0" specular="0 0 0"/>
    <map znear="0.004" zfar="6"/>
  </visual>
  <asset>
    <texture name="wood" type="2d" file="wood.png"/>
    <texture name="tiles" type="2d" file="tiles.png"/>
    <texture name="plaster" type="2d" file="plaster.png"/>
    <material name="wood" texture="wood" texrepeat="1 1" specular="0.1" reflectance="0"/>
    <material name="tiles" texture="tiles" texrepeat="3 3" specular="0" reflectance="0"/>
    <material name="plaster" texture="plaster" texrepeat="2 1" specular="0" reflectance="0"/>
  </asset>
  <worldbody>
    <light directional="true" castshadow="false" pos="0 0 3" dir="0.3 0.2 -1" diffuse="0.45 0.45 0.43" specular="0.1 0.1 0.1"/>
    <light directional="true" castshadow="false" pos="0 0 3" dir="-0.4 -0.3 -1" diffuse="0.2 0.2 0.22" specular="0 0 0"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="tiles" contype="0" conaffinity="0"/>
    <geom name="wall_front" type="plane" size="3 1.5 0.1" pos="2.2 0 1.5" zaxis="-1 0 0" material="plaster" contype="0" conaffinity="0"/>
    <geom name="wall_left" type="plane" size="3 1.5 0.1" pos="0 1.8 1.5" zaxis="0 -1 0" material="plaster" contype="0" conaffinity="0"/>
    <geom name="wall_right" type="plane" size="3 1.5 0.1" pos="0 -1.8 1.5" zaxis="0 1 0" material="plaster" contype="0" conaffinity="0"/>
    <geom name="table_top" type="plane" size="{table_hx:.3f} {table_hy:.3f} 0.01" pos="{table_cx:.3f} {table_cy:.3f} {TABLE_TOP_Z}" material="wood" contype="0" conaffinity="0"/>
    <geom name="table_slab" type="box" size="{table_hx:.3f} {table_hy:.3f} 0.02" pos="{table_cx:.3f} {table_cy:.3f} {TABLE_TOP_Z - 0.0201:.4f}" rgba="0.42 0.29 0.18 1" contype="0" conaffinity="0"/>
    {legs}
    {objects}
    {arms}
    <camera name="head" pos="0 0 1.4" quat="1 0 0 0" fovy="{fovy_deg:.6f}"/>
  </worldbody>
</mujoco>
"""
    return xml, assets
