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
    rotation: np.ndarray  # (C,) layout frame's turn in the world (rad)
    offset: np.ndarray  # (C, 2) layout frame's origin in the world
    goal: np.ndarray  # (C, 3) goal x, y, yaw (robot for Fit, pushed block for Push)
    robot_start: np.ndarray  # (C, 2, 3) layout-frame box [low, high] of x, y, yaw
    pushed_start: np.ndarray  # (C, 2, 3) the same for the pushed block (Push only)
    ledge: np.ndarray  # (C,) layout-frame x beyond which a block falls (Push; inf for Fit)

    @property
    def walls(self) -> int:
        return self.corners.shape[1] - 1


def rotate(points, angle):
    """Points (..., 2) turned by `angle` about the origin (numpy or jax, traced or not)."""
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


def chain(anchor, headings_deg, lengths) -> list:
    """Corners of a wall chain that starts at `anchor` and runs each wall `lengths[i]` along
    heading `headings_deg[i]` (degrees from +x): the corner-connected chain of section 4."""
    corners = [np.asarray(anchor, float)]
    for heading, length in zip(np.radians(headings_deg), lengths):
        corners.append(corners[-1] + length * np.array([np.cos(heading), np.sin(heading)]))
    return [tuple(c) for c in corners]


def _fit(p: dict):
    """Block Fit's chain, ours (the paper's layouts are unpublished): anchored at the
    layout origin, a shelf (wall 0) runs `shelf_length` along `shelf_heading`; at its far
    end a face `step` long (wall 1) drops to the slot's roof (wall 2), which runs back under
    the shelf `slot_depth`; the slot's floor is the goal wall (wall 3, the paper's orange
    wall), `slot_width` long, whose normal faces out along the shelf; the floor (wall 4)
    runs `floor_length` out from under the slot, turned `floor_tilt` from the shelf. The
    slot and the walls after the shelf are turned `slot_tilt` together. The robot starts
    in the box `start_x` x `start_y` above the shelf: the shelf stands between it and the
    slot, which it reaches only around the shelf's far corner. Lengths and angles are the
    configuration, so the slot and the goal move when they change."""
    shelf, tilt = p["shelf_heading"], p["slot_tilt"]
    headings = [shelf, shelf - 90.0 + tilt, shelf - 180.0 + tilt, shelf - 90.0 + tilt,
                shelf + tilt + p["floor_tilt"]]
    lengths = [p["shelf_length"], p["step"], p["slot_depth"], p["slot_width"],
               p["floor_length"]]
    corners = chain((0.0, 0.0), headings, lengths)
    goal_mid = (np.array(corners[3]) + np.array(corners[4])) / 2
    normal_heading = np.radians(shelf + tilt)  # the goal wall's (left) normal
    normal = np.array([np.cos(normal_heading), np.sin(normal_heading)])
    goal = (*(goal_mid + (WALL_HALF_THICKNESS + ROBOT_HALF_SIZE) * normal),
            normal_heading)  # the block's x axis on the goal wall's normal
    start = [[p["start_x"][0], p["start_y"][0], -np.pi / 6],
             [p["start_x"][1], p["start_y"][1], np.pi / 6]]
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


def parse_motion(text: str) -> tuple[float, float, float]:
    """(dx m, dy m, turn deg) of a rigid motion's text "DX,DY,DEG" ("" no motion); a
    ValueError naming the text otherwise."""
    if not text:
        return (0.0, 0.0, 0.0)
    try:
        dx, dy, turn = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"layout_motion {text!r}: expected DX,DY,DEG (metres, metres, "
                         f"degrees), e.g. '0.3,0,0'") from None
    if not all(np.isfinite((dx, dy, turn))):
        raise ValueError(f"layout_motion {text!r}: need finite numbers")
    return (dx, dy, turn)


def load(task: str, wall_edit: str = "", motion: str = "") -> Layouts:
    """All configurations of "blockfit" or "blockpush" (tasks/block/configurations/), each
    chain with `wall_edit` (`edit_chain`) made to it, and every configuration (walls,
    starts, goal) moved rigidly in the world by `motion` (`parse_motion`: turned about the
    world origin, then shifted), which leaves each task the same."""
    builders = {"blockfit": _fit, "blockpush": _push}
    if task not in builders:
        raise ValueError(f"unknown block task {task!r}; expected one of {sorted(builders)}")
    dx, dy, turn = parse_motion(motion)
    spec = json.loads((LAYOUT_DIR / f"{task}.json").read_text())
    rows = []
    for config in spec["configs"]:
        params = {**spec["defaults"], **{k: v for k, v in config.items()
                                          if k not in ("name", "split", "of")}}
        unknown = set(params) - set(spec["defaults"])
        if unknown or config["split"] not in SPLITS:
            raise ValueError(f"{task} config {config['name']}: bad keys {unknown} or split")
        corners, goal, robot, pushed, ledge = builders[task](params)
        corners = edit_chain(corners, wall_edit)
        angle = np.radians(params["rotation"] + turn)
        offset = np.array([dx, dy])
        goal_yaw = (goal[2] + angle + np.pi) % (2 * np.pi) - np.pi if task == "blockfit" else 0.0
        rows.append((config["name"], config["split"],
                     np.asarray(rotate(np.array(corners), angle)) + offset, angle, offset,
                     np.array([*(np.asarray(rotate(np.array(goal[:2]), angle)) + offset),
                               goal_yaw]), np.array(robot), np.array(pushed), ledge))
    names, splits, corners, angles, offsets, goals, robots, pusheds, ledges = zip(*rows)
    return Layouts(names, splits, np.array(corners, np.float32), np.array(angles, np.float32),
                   np.array(offsets, np.float32), np.array(goals, np.float32),
                   np.array(robots, np.float32), np.array(pusheds, np.float32),
                   np.array(ledges, np.float32))


def to_world(points, angle, offset):
    """Layout-frame points (..., 2 or more: x, y first) in the world, x and y alone:
    turned by `angle`, then moved by `offset` (numpy or jax, traced or not)."""
    return rotate(points, angle) + offset


def to_layout(points, angle, offset):
    """World points (..., 2 or more: x, y first) in the layout frame, x and y alone
    (`to_world`'s inverse)."""
    return rotate(points[..., :2] - offset, -angle)


def wrap_angle(a):
    return (a + jnp.pi) % (2 * jnp.pi) - jnp.pi


def angle_error(yaw, goal_yaw, symmetry: int = 1):
    """|yaw - goal| in [0, pi / symmetry]: the absolute angle difference of appendix B.1
    (`symmetry` 1), or modulo a shape's `symmetry`-fold turn (4: a square block fits a
    square slot four ways; ours, a named setting)."""
    period = 2 * jnp.pi / symmetry
    return jnp.abs((yaw - goal_yaw + period / 2) % period - period / 2)
