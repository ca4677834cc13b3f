"""`python -m experiments.figures`: a PNG of every block-task configuration (walls, start
regions, goal) under experiments/figures/."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tasks import block_layouts  # noqa: E402

OUT = Path(__file__).parent / "figures"


def _box(ax, box, angle, color, label):
    (x0, y0, _), (x1, y1, _) = box
    corners = block_layouts.rotate(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]),
                                   angle)
    ax.fill(corners[:, 0], corners[:, 1], color=color, alpha=0.25, label=label)


def draw(task: str) -> Path:
    layouts = block_layouts.load(task)
    n = len(layouts.names)
    cols = 6
    fig, axes = plt.subplots(int(np.ceil(n / cols)), cols, figsize=(3 * cols, 3 * np.ceil(n / cols)))
    for i, ax in enumerate(axes.ravel()):
        if i >= n:
            ax.axis("off")
            continue
        corners, angle = layouts.corners[i], layouts.rotation[i]
        ax.plot(corners[:, 0], corners[:, 1], color="0.3", lw=4, solid_capstyle="round")
        if task == "blockfit":
            ax.plot(corners[2:4, 0], corners[2:4, 1], color="orange", lw=4)
        _box(ax, layouts.robot_start[i], angle, "green", "robot start")
        if task == "blockpush":
            _box(ax, layouts.pushed_start[i], angle, "red", "pushed start")
        gx, gy, _ = layouts.goal[i]
        ax.plot(gx, gy, "*", color="orange", ms=14, label="goal")
        ax.set_title(f"{layouts.names[i]} ({layouts.splits[i]})")
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    axes.ravel()[0].legend(fontsize=6, loc="lower left")
    fig.suptitle(f"{task}: wall chains (grey; goal wall orange), start regions, goal")
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / f"{task}_configs.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


if __name__ == "__main__":
    for task in ("blockfit", "blockpush"):
        print(draw(task))
