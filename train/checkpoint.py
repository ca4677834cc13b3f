"""A run's resume checkpoint (`resume/` in its directory): each seed's learner (orbax)
and the curves so far after the last finished segment, with `state.json` naming them, the
config and the code that made them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path

import numpy as np

from train.config import TrainConfig
from train.record import code_digest, code_revision, write_json_atomic

RESUME_DIR = "resume"


def save_segment(checkpoint: Path, config: TrainConfig, learner, curves: list,
                 next_update: int, train_s: float) -> None:
    """Checkpoint `learner` (orbax) and `curves` (one dict per segment, numpy) at
    `next_update` under `checkpoint`: both are written under new names, then `state.json`
    names them (atomically), then older ones go, so a process killed at any point leaves
    the last complete checkpoint."""
    import orbax.checkpoint as ocp

    name = f"update_{next_update}"
    checkpointer = ocp.StandardCheckpointer()
    checkpointer.save((checkpoint / name).resolve(), learner, force=True)
    checkpointer.wait_until_finished()
    parts = {f"{i}/{key}": value for i, part in enumerate(curves) for key, value in part.items()}
    temporary = checkpoint / f".{name}.curves.npz"
    np.savez(temporary, **parts)
    os.replace(temporary, checkpoint / f"{name}.curves.npz")
    write_json_atomic(checkpoint / "state.json", {
        "config": dataclasses.asdict(config), "revision": code_revision(),
        "code": code_digest(), "next_update": next_update, "segments": len(curves),
        "train_s": train_s,
        "name": name})
    for old in checkpoint.glob("update_*"):
        if not old.name.startswith(f"{name}.") and old.name != name:
            shutil.rmtree(old) if old.is_dir() else old.unlink()


def restore_segment(checkpoint: Path, config: TrainConfig, learner):
    """(learner, curves, next update, train seconds) from `checkpoint`, the learner restored
    onto the shardings of `learner`; None, saying why, where there is none or it was made
    by another config or other code (`code_digest`: a commit that changes only results,
    comments or docstrings keeps a checkpoint valid)."""
    import orbax.checkpoint as ocp

    state_file = checkpoint / "state.json"
    if not state_file.exists():
        return None
    state = json.loads(state_file.read_text())
    if state["config"] != dataclasses.asdict(config) or state.get("code") != code_digest():
        print(f"{checkpoint} was made by another config or other code (revision "
              f"{state['revision']}): starting the run afresh", flush=True)
        return None
    restored = ocp.StandardCheckpointer().restore((checkpoint / state["name"]).resolve(), learner)
    with np.load(checkpoint / f"{state['name']}.curves.npz") as parts:
        curves = [{key.split("/", 1)[1]: parts[key] for key in parts.files
                   if key.startswith(f"{i}/")} for i in range(state["segments"])]
    return restored, curves, state["next_update"], state["train_s"]
