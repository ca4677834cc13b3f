"""Block Fit's wall layouts pose the paper's question (section 4, appendix D.1): the goal
moves with the walls, test layouts are delta changes of train layouts, and the robot
starts where the walls stand between it and the goal."""

import itertools
import json

import numpy as np
import pytest

from tasks.block import layouts as block_layouts
from tasks.block.fit import SHELF
from tasks.block.layouts import LAYOUT_DIR, ROBOT_HALF_SIZE, WALL_HALF_THICKNESS

pytestmark = pytest.mark.smoke  # numpy alone: the smoke tier runs it first

FIT = block_layouts.load("blockfit")
SPEC = json.loads((LAYOUT_DIR / "blockfit.json").read_text())
ANGLES = ("shelf_heading", "slot_tilt", "floor_tilt", "rotation")  # degrees; the rest metres


def split_ids(split):
    return [i for i, s in enumerate(FIT.splits) if s == split]


def point_segment(x, a, b) -> float:
    """The least distance from point x to segment ab (2D)."""
    t = np.clip(np.dot(x - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(x - (a + t * (b - a))))


def segment_distance(p, q, a, b) -> float:
    """The least distance between segments pq and ab (2D)."""
    cross = lambda u, v: u[0] * v[1] - u[1] * v[0]
    d1, d2 = cross(q - p, a - p), cross(q - p, b - p)
    d3, d4 = cross(b - a, p - a), cross(b - a, q - a)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(point_segment(p, a, b), point_segment(q, a, b), point_segment(a, p, q),
               point_segment(b, p, q))


def start_points(i):
    """The corners and centre of configuration i's start box, in the world."""
    (x0, y0, _), (x1, y1, _) = FIT.robot_start[i]
    box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [(x0 + x1) / 2, (y0 + y1) / 2]])
    return np.asarray(block_layouts.to_world(box, FIT.rotation[i], FIT.offset[i]))


def angle_between(a, b):
    return abs(np.degrees(np.angle(np.exp(1j * (a - b)))))


def test_train_goals_spread_in_position_and_orientation():
    goals = FIT.goal[split_ids("train")]
    distances = [np.linalg.norm(a[:2] - b[:2]) for a, b in itertools.combinations(goals, 2)]
    turns = [angle_between(a[2], b[2]) for a, b in itertools.combinations(goals, 2)]
    assert max(distances) >= 0.3 and np.median(distances) >= 0.1, distances
    assert max(turns) >= 90 and np.median(turns) >= 5, turns


def test_no_test_goal_coincides_with_a_train_goal():
    train = FIT.goal[split_ids("train")]
    for i in split_ids("test-small") + split_ids("test-large"):
        for goal in train:
            apart = np.linalg.norm(FIT.goal[i, :2] - goal[:2]) >= 0.03
            assert apart or angle_between(FIT.goal[i, 2], goal[2]) >= 3, FIT.names[i]


def test_test_layouts_are_small_or_large_delta_changes_of_a_train_layout():
    """Each test layout changes the train layout it names ('of') by a few degrees or
    centimetres (test-small: at most 5 deg and 6 cm) or by more (test-large: 6 to 10 deg
    or 10 cm and more)."""
    by_name = {c["name"]: {**SPEC["defaults"], **c} for c in SPEC["configs"]}
    for config in SPEC["configs"]:
        if config["split"] == "train":
            continue
        train = by_name[config["of"]]
        assert train["split"] == "train", config["name"]
        mine = by_name[config["name"]]
        turns = [abs(mine[k] - train[k]) for k in ANGLES]
        lengths = [abs(mine[k] - train[k]) for k in SPEC["defaults"]
                   if k not in ANGLES and not isinstance(mine[k], list)]
        assert max(turns) > 0 or max(lengths) > 0, config["name"]
        if config["split"] == "test-small":
            assert max(turns) <= 5 and max(lengths) <= 0.06, config["name"]
        else:
            assert max(turns) <= 10 and (max(turns) >= 6 or max(lengths) >= 0.1), config["name"]


def test_starts_are_clear_of_the_walls_and_walled_off_from_the_goal():
    """The robot starts clear of every wall, and the straight line from anywhere in its
    start box to the goal crosses the shelf: it cannot proceed directly to the goal."""
    clearance = ROBOT_HALF_SIZE * np.sqrt(2) + WALL_HALF_THICKNESS
    for i in range(len(FIT.names)):
        corners = FIT.corners[i]
        for point in start_points(i):
            walls = [point_segment(point, a, b) for a, b in zip(corners, corners[1:])]
            assert min(walls) > clearance, (FIT.names[i], point, walls)
            shelf = corners[SHELF], corners[SHELF + 1]
            assert segment_distance(point, FIT.goal[i, :2], *shelf) == 0.0, (FIT.names[i], point)


def test_a_rigid_motion_moves_every_part_of_a_layout_alike():
    moved = block_layouts.load("blockfit", motion="0.3,-0.2,30")
    turn = np.radians(30.0)
    expected = np.asarray(block_layouts.rotate(FIT.corners, turn)) + [0.3, -0.2]
    np.testing.assert_allclose(moved.corners, expected, atol=1e-5)
    np.testing.assert_allclose(moved.goal[:, 2], np.angle(np.exp(1j * (FIT.goal[:, 2] + turn))),
                               atol=1e-5)
    for i in range(len(FIT.names)):  # the start box goes with the walls
        points = np.asarray(block_layouts.to_world(
            np.asarray(block_layouts.to_layout(start_points(i), FIT.rotation[i], FIT.offset[i])),
            moved.rotation[i], moved.offset[i]))
        np.testing.assert_allclose(points, np.asarray(block_layouts.rotate(start_points(i), turn))
                                   + [0.3, -0.2], atol=1e-5)
    with pytest.raises(ValueError, match="expected DX,DY,DEG"):
        block_layouts.load("blockfit", motion="0.3")


def test_the_goal_angle_is_the_absolute_difference_unless_a_symmetry_is_named():
    quarter = np.pi / 2
    assert float(block_layouts.angle_error(quarter, 0.0)) == pytest.approx(quarter)
    assert float(block_layouts.angle_error(quarter, 0.0, symmetry=4)) == pytest.approx(0.0, abs=1e-6)
    assert float(block_layouts.angle_error(np.pi - 0.1, -np.pi + 0.1)) == pytest.approx(0.2)
