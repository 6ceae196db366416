"""robots/<name>.yaml hold DESIGN.md's Table 3 facts for all 15 morphologies."""

from __future__ import annotations

import pytest

from ego2robot import config

TABLE = {  # name: (arms, dof, stroke mm, reach m)
    "panda": (1, 7, (0, 80), 1.272),
    "kinova_gen3": (1, 7, (0, 85), 1.337),
    "iiwa": (1, 7, (0, 85), 1.411),
    "sawyer": (1, 7, (14, 79), 1.420),
    "fr3": (1, 7, (0, 80), 1.272),
    "xarm7": (1, 7, (0, 85), 1.290),
    "ur5e": (1, 6, (0, 85), 1.236),
    "ur10e": (1, 6, (0, 85), 1.627),
    "jaco": (1, 6, (0, 125), 1.200),
    "viperx": (1, 6, (15, 87), 0.911),
    "widowx": (1, 6, (11, 55), 0.787),
    "arx_l5": (1, 6, (0, 88), 0.855),
    "piper": (1, 6, (0, 70), 0.883),
    "yam": (1, 6, (4, 75), 0.866),
    "aloha_agilex": (2, 6, (7, 102), 0.853),
}


def test_all15_is_the_table():
    assert sorted(config.morphologies(config.load_params())) == sorted(TABLE)


@pytest.mark.parametrize("name", sorted(TABLE))
def test_facts(name):
    facts = config.robot_facts(name)
    arms, dof, stroke, reach = TABLE[name]
    assert (facts["arms"], facts["dof"], tuple(facts["gripper"]["stroke_mm"]), facts["reach_m"]) == (
        arms,
        dof,
        stroke,
        reach,
    )
    assert facts["kinematics_source"].strip()
