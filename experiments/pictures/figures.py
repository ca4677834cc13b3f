"""`python -m experiments.pictures.figures`: a PNG of every configuration of each registered
task that draws its configurations (`plot_configuration(axes, config_id)`: the block
tasks' walls, start regions and goal) under experiments/pictures/figures/."""

from __future__ import annotations

if __name__ == "__main__":  # an entry point: XLA flags and a quiet MJX before either starts
    from tasks.runtime import prepare_process

    prepare_process()

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import tasks  # noqa: E402
from tasks.base import has_hook  # noqa: E402

OUT = Path(__file__).parent / "figures"


def draw(name: str, env) -> Path:
    """One panel per configuration of task `name`'s env, to OUT/<name>_configs.png."""
    n = len(env.config_names)
    splits = {int(i): split for split in ("train", "test-small", "test-large")
              for i in env.split_ids(split)}
    cols = 6
    fig, axes = plt.subplots(int(np.ceil(n / cols)), cols, figsize=(3 * cols, 3 * np.ceil(n / cols)))
    for i, ax in enumerate(axes.ravel()):
        if i >= n:
            ax.axis("off")
            continue
        env.plot_configuration(ax, i)
        ax.set_title(f"{env.config_names[i]} ({splits.get(i, '-')})")
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    axes.ravel()[0].legend(fontsize=6, loc="lower left")
    fig.suptitle(f"{name}: every configuration")
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / f"{name}_configs.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


if __name__ == "__main__":
    for name in tasks.names():
        env = tasks.make(name)
        if has_hook(env, "plot_configuration"):
            print(draw(name, env))
