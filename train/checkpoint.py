"""A run's resume checkpoint (`resume/` in its directory): each seed's learner (orbax),
its envs mid-episode (orbax, `update_N.envs`) and the curves so far after the last
finished segment, with `state.json` naming them, each file's SHA-256, the config and the
code that made them. The envs are the one part a checkpoint may travel without (they are
the largest): a resume without them restarts the envs (`train.run.run_segments`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from train.config import TrainConfig, recorded_config
from train.integrity import (CheckpointError, file_digest, folder_digests, read_json,
                             restore_checked, verify_digests)
from train.record import code_digest, code_revision, write_json_atomic

RESUME_DIR = "resume"


def save_segment(checkpoint: Path, config: TrainConfig, learner, rollouts, curves: list,
                 next_update: int, train_s: float, compiles: list,
                 env_restarts: list[int]) -> None:
    """Checkpoint `learner` and `rollouts` (orbax) and `curves` (one dict per segment,
    numpy) at `next_update` under `checkpoint`: all are written under new names, then
    `state.json` names them with each file's SHA-256 (atomically; the envs' apart, as
    `env_files`) beside the compile figures of every process so far (`compiles`) and the
    updates at which envs restarted, then older ones go, so a process killed at any point
    leaves the last complete checkpoint."""
    import orbax.checkpoint as ocp

    name = f"update_{next_update}"
    checkpointer = ocp.StandardCheckpointer()
    checkpointer.save((checkpoint / name).resolve(), learner, force=True)
    checkpointer.save((checkpoint / f"{name}.envs").resolve(), sized_leaves(rollouts),
                      force=True)
    checkpointer.wait_until_finished()
    parts = {f"{i}/{key}": value for i, part in enumerate(curves) for key, value in part.items()}
    temporary = checkpoint / f".{name}.curves.npz"
    np.savez(temporary, **parts)
    os.replace(temporary, checkpoint / f"{name}.curves.npz")
    files = {f"{name}/{path}": digest for path, digest in folder_digests(checkpoint / name).items()}
    files[f"{name}.curves.npz"] = file_digest(checkpoint / f"{name}.curves.npz")
    env_files = {f"{name}.envs/{path}": digest
                 for path, digest in folder_digests(checkpoint / f"{name}.envs").items()}
    write_json_atomic(checkpoint / "state.json", {
        "config": dataclasses.asdict(config), "revision": code_revision(),
        "code": code_digest(), "next_update": next_update, "segments": len(curves),
        "train_s": train_s, "compiles": compiles, "name": name, "files": files,
        "env_files": env_files, "env_restarts": env_restarts})
    for old in checkpoint.glob("update_*"):
        if not old.name.startswith(f"{name}.") and old.name != name:
            shutil.rmtree(old) if old.is_dir() else old.unlink()


def checked_state(checkpoint: Path, config: TrainConfig, resume: bool) -> dict | None:
    """The `state.json` of the checkpoint under `checkpoint` that `config`'s run goes on
    from (with `resume`), every file it names checked against its SHA-256, before anything
    compiles; None where there is none (said, with `resume`). A CheckpointError, one line,
    where it is damaged, where it was made by another config (naming the keys) or other
    code (`code_digest`: a commit that changes only results, comments or docstrings keeps
    a checkpoint valid), or where a run without `resume` would overwrite it."""
    state_file = checkpoint / "state.json"
    if not state_file.exists():
        if resume:
            print(f"--resume: no checkpoint in {checkpoint}: training from the start",
                  flush=True)
        return None
    delete = f"delete {checkpoint} to train afresh"
    state = read_json(state_file, delete)
    if not resume:
        raise CheckpointError(f"{checkpoint} holds this folder's run at update "
                              f"{state.get('next_update', '?')}: pass --resume to go on from "
                              f"it, or {delete}")
    recorded, wanted = state.get("config", {}), dataclasses.asdict(config)
    changed = [f"{key} {recorded.get(key)!r} there, {value!r} now"
               for key, value in wanted.items() if recorded.get(key) != value]
    if changed:
        raise CheckpointError(f"{checkpoint} was made with another config "
                              f"({', '.join(changed)}); {delete}")
    if state.get("code") != code_digest():
        raise CheckpointError(f"{checkpoint} was made by other code (revision "
                              f"{state.get('revision')}); run that code to go on, or {delete}")
    if "files" in state:  # a checkpoint written before checksums: its restore is checked
        verify_digests(checkpoint, state["files"], delete)
    if has_envs(checkpoint, state):
        verify_digests(checkpoint, state["env_files"], delete)
    try:
        np.load(checkpoint / f"{state['name']}.curves.npz").close()
    except (OSError, ValueError, KeyError) as error:
        raise CheckpointError(f"{checkpoint / (state.get('name', '?') + '.curves.npz')} is not "
                              f"readable ({error}); {delete}") from None
    return state


def has_envs(checkpoint: Path, state: dict) -> bool:
    """Whether the checkpoint that `state` names came with its envs (`save_segment`)."""
    return bool(state.get("env_files")) and (checkpoint / f"{state['name']}.envs").is_dir()


def sized_leaves(tree) -> dict:
    """`tree`'s leaves that hold values, by their index among its leaves: what a checkpoint
    stores of the envs. Orbax refuses arrays of zero size (MJX's `act` where a model has no
    activations), which `with_empty_leaves` rebuilds from the shapes alone."""
    return {str(i): leaf for i, leaf in enumerate(jax.tree.leaves(tree))
            if math.prod(leaf.shape)}


def with_empty_leaves(sized: dict, template):
    """`template`'s tree (arrays or shape structs) with `sized_leaves`' values in place and
    zeros of its zero-size leaves' shapes, dtypes and shardings."""
    leaves, tree = jax.tree.flatten(template)
    return jax.tree.unflatten(tree, [
        sized[str(i)] if math.prod(leaf.shape)
        else jnp.zeros(leaf.shape, leaf.dtype, device=getattr(leaf, "sharding", None))
        for i, leaf in enumerate(leaves)])


def restore_segment(checkpoint: Path, state: dict, learner, rollouts):
    """(learner, rollouts or None where the checkpoint came without its envs, curves,
    next update, train seconds, the compile figures of the processes that made it, the
    updates at which envs restarted) of the checkpoint under `checkpoint` that
    `checked_state` gave `state`, restored onto the shardings of `learner` and `rollouts`
    and checked finite (a checkpoint older than those figures gives none)."""
    delete = f"delete {checkpoint} to train afresh"
    restored = restore_checked(checkpoint / state["name"], delete, learner)
    envs = (with_empty_leaves(restore_checked(checkpoint / f"{state['name']}.envs", delete,
                                              sized_leaves(rollouts)), rollouts)
            if has_envs(checkpoint, state) else None)
    with np.load(checkpoint / f"{state['name']}.curves.npz") as parts:
        curves = [{key.split("/", 1)[1]: parts[key] for key in parts.files
                   if key.startswith(f"{i}/")} for i in range(state["segments"])]
    return (restored, envs, curves, state["next_update"], state["train_s"],
            state.get("compiles", []), state.get("env_restarts", []))


def cut_off_learner(checkpoint: Path) -> tuple[TrainConfig, dict]:
    """(config, learner: every seed's, stacked) of the run cut off at the checkpoint under
    `checkpoint`, its files checked as `checked_state` checks them and the learner finite;
    for evaluating where that run stood (experiments.studies.transfer,
    experiments.pictures.rollout)."""
    remedy = f"take another checkpoint of that run than {checkpoint}"
    state = read_json(checkpoint / "state.json", remedy)
    if "files" in state:
        verify_digests(checkpoint, state["files"], remedy)
    return recorded_config(state["config"]), restore_checked(checkpoint / state["name"], remedy)
