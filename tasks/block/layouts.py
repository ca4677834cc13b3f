"""Wall layouts of the block tasks as data (paper section 4, appendix D.1-D.2).

A layout is a corner-connected chain of walls c_0 -> c_1 -> ... -> c_W. Each wall's normal v
is the left-hand normal of its direction, which the chains are drawn so that it points to
the free side. Layouts are written in a layout frame (tasks/block/configurations/*.json,
parameters only) and turned here into world-frame arrays indexed by configuration, so that one
compiled program steps every configuration of a split.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from tasks.base import SPLITS

LAYOUT_DIR = Path(__file__).parent / "configurations"
WALL_HALF_THICKNESS = 0.05
ROBOT_HALF_SIZE = 0.15  # the paper's Fit threshold 0.16 m is "about half the block width"
PUSHED_HALF_SIZE = 0.05  # Push threshold 0.05 m is "about half the target block width"


@dataclass(frozen=True)
class Layouts:
    """World-frame geometry of C configurations (numpy, leading axis C)."""

    names: tuple[str, ...]
    splits: tuple[str, ...]
    corners: np.ndarray  # (C, W+1, 2) chain corners
    rotation: np.ndarray  # (C,) layout-frame rotation (rad)
    goal: np.ndarray  # (C, 3) goal x, y, yaw (robot for Fit, pushed block for Push)
    robot_start: np.ndarray  # (C, 2, 3) layout-frame box [low, high] of x, y, yaw
    pushed_start: np.ndarray  # (C, 2, 3) the same for the pushed block (Push only)
    ledge: np.ndarray  # (C,) layout-frame x beyond which a block falls (Push; inf for Fit)

    @property
    def walls(self) -> int:
        return self.corners.shape[1] - 1


def rotate(points, angle):
    """Points (..., 2) turned by `angle` about the origin: layout frame to world frame (and
    world to layout with -angle). numpy or jax arrays, traced or not."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    x, y = points[..., 0], points[..., 1]
    return jnp.stack([c * x - s * y, s * x + c * y], -1)


def wall_frames(corners: np.ndarray):
    """Mid-points, unit directions and left normals of the walls of chains (..., W+1, 2)."""
    start, end = corners[..., :-1, :], corners[..., 1:, :]
    direction = end - start
    length = np.linalg.norm(direction, axis=-1)
    direction = direction / length[..., None]
    normal = np.stack([-direction[..., 1], direction[..., 0]], -1)
    return (start + end) / 2, direction, normal, length


def _fit(p: dict):
    """Slot of width `slot_width` with the goal wall at its bottom, shelves either side."""
    half = p["slot_width"] / 2
    hl, hr = p["left_height"], p["right_height"]
    tl, tr = np.radians(p["left_tilt"]), np.radians(p["right_tilt"])
    c1 = (-half - hl * np.tan(tl), hl)
    c4 = (half + hr * np.tan(tr), hr)
    corners = [(c1[0] - p["left_shelf"], hl), c1, (-half, 0.0), (half, 0.0), c4,
               (c4[0] + p["right_shelf"], hr)]
    top = max(hl, hr)
    goal = (0.0, WALL_HALF_THICKNESS + ROBOT_HALF_SIZE)
    start = [[-1.1, top + 0.35, -np.pi / 6], [1.1, top + 0.8, np.pi / 6]]
    return corners, goal, start, [[0, 0, 0], [0, 0, 0]], np.inf


def _push(p: dict):
    """Stop wall, top wall, vertical wall (pushed along) and floor out to the ledge."""
    height, tilt = p["wall_height"], np.radians(p["wall_tilt"])
    depth = 0.5  # the floor lies this far below the vertical wall's y = 0 level
    top_corner = np.array([0.0, height])
    foot = top_corner + (height + depth) / np.cos(tilt) * np.array([np.sin(tilt), -np.cos(tilt)])
    corners = [(-p["top_length"], height + p["stop_height"]), (-p["top_length"], height),
               tuple(top_corner), tuple(foot), (foot[0] + p["floor_length"], foot[1])]
    wall_x = lambda y: (height - y) * np.tan(tilt)  # the vertical wall's x at height y
    clearance = WALL_HALF_THICKNESS + PUSHED_HALF_SIZE
    goal = (-p["top_length"] + clearance, height + clearance)
    pushed = [[wall_x(0.05) + clearance, 0.05, -0.2], [wall_x(0.25) + clearance + 0.08, 0.25, 0.2]]
    robot = [[wall_x(-0.3) + 0.22, -0.3, -0.3], [wall_x(-0.15) + 0.4, -0.15, 0.3]]
    return corners, goal, robot, pushed, foot[0] + p["floor_length"]


WALL_EDITS = ("", "distractor-wall", "split-last-wall", "without-last-wall")
DISTRACTOR_DROP = 0.6  # how far the distractor wall hangs below the chain's last corner (m)


def check_wall_edit(edit: str) -> None:
    """A ValueError unless `edit` is one of `WALL_EDITS`."""
    if edit not in WALL_EDITS:
        raise ValueError(f"wall_edit must be one of {WALL_EDITS}, got {edit!r}")


def edit_chain(corners: list, edit: str) -> list:
    """A layout-frame corner chain with one of `WALL_EDITS` made to it (the bank then grows
    or shrinks by one wall's controllers): "distractor-wall" hangs a wall `DISTRACTOR_DROP`
    below the chain's last corner, away from the goal and the starts (past Fit's right
    shelf, below Push's ledge); "split-last-wall" cuts the last wall in two at its middle;
    "without-last-wall" takes it out (Fit's right shelf, Push's floor)."""
    check_wall_edit(edit)
    corners = [tuple(c) for c in corners]
    (x0, y0), (x1, y1) = corners[-2], corners[-1]
    if edit == "distractor-wall":
        return corners + [(x1, y1 - DISTRACTOR_DROP)]
    if edit == "split-last-wall":
        return corners[:-1] + [((x0 + x1) / 2, (y0 + y1) / 2), (x1, y1)]
    if edit == "without-last-wall":
        return corners[:-1]
    return corners


def load(task: str, wall_edit: str = "") -> Layouts:
    """All configurations of "blockfit" or "blockpush" (tasks/block/configurations/), each
    chain with `wall_edit` (`edit_chain`) made to it."""
    builders = {"blockfit": _fit, "blockpush": _push}
    if task not in builders:
        raise ValueError(f"unknown block task {task!r}; expected one of {sorted(builders)}")
    spec = json.loads((LAYOUT_DIR / f"{task}.json").read_text())
    rows = []
    for config in spec["configs"]:
        params = {**spec["defaults"], **{k: v for k, v in config.items()
                                          if k not in ("name", "split")}}
        unknown = set(params) - set(spec["defaults"])
        if unknown or config["split"] not in SPLITS:
            raise ValueError(f"{task} config {config['name']}: bad keys {unknown} or split")
        corners, goal, robot, pushed, ledge = builders[task](params)
        corners = edit_chain(corners, wall_edit)
        angle = np.radians(params["rotation"])
        goal_yaw = angle if task == "blockfit" else 0.0
        rows.append((config["name"], config["split"], rotate(np.array(corners), angle), angle,
                     np.array([*rotate(np.array(goal), angle), goal_yaw]), np.array(robot),
                     np.array(pushed), ledge))
    names, splits, corners, angles, goals, robots, pusheds, ledges = zip(*rows)
    return Layouts(names, splits, np.array(corners, np.float32), np.array(angles, np.float32),
                   np.array(goals, np.float32), np.array(robots, np.float32),
                   np.array(pusheds, np.float32), np.array(ledges, np.float32))


def wrap_angle(a):
    return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def square_angle_error(yaw, goal_yaw):
    """|yaw - goal| modulo the square block's quarter-turn symmetry, in [0, pi/4]."""
    return jnp.abs((yaw - goal_yaw + jnp.pi / 4) % (jnp.pi / 2) - jnp.pi / 4)
