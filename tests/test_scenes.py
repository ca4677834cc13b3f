"""Every scene file of tasks/ is valid MJCF that MuJoCo loads as it is, and every scene with
the arm has its home posture as a keyframe."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

import tasks
from tasks.franka import door, panda

SCENES = sorted(Path(tasks.__file__).parent.glob("*/xmls/*.xml"))


def test_every_family_has_scenes():
    assert {path.parent.parent.name for path in SCENES} == {"block", "franka"}


@pytest.mark.smoke
@pytest.mark.parametrize("path", SCENES, ids=lambda p: f"{p.parent.parent.name}/{p.name}")
def test_scene_file_loads_with_home_keyframe_where_it_has_the_arm(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nbody > 1
    has_arm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "joint1") >= 0
    if has_arm:
        arm = [model.jnt_qposadr[model.joint(f"joint{i + 1}").id] for i in range(panda.NUM_JOINTS)]
        np.testing.assert_array_equal(model.key("home").qpos[arm], panda.HOME)


def test_door_constants_match_its_scene():
    """door.py's lever length, finger travel and strike gap are those of its MJCF."""
    spec = door.scene_spec(door.DoorSettings(), door.HANDLE_POSITIONS["train"][0])
    model = spec.compile()
    assert 2 * model.geom("lever").size[0] == pytest.approx(door.LEVER_LENGTH)
    assert model.jnt_range[model.joint("finger_left").id, 1] == door.FINGER_TRAVEL
    panel = model.geom("panel")
    free_edge = model.body("panel").pos[1] - 2 * panel.size[1]
    strike = model.geom("strike")
    assert free_edge - (strike.pos[1] + strike.size[1]) == pytest.approx(door.STRIKE_GAP)
