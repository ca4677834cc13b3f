"""What a run left is what it wrote: each checkpoint file's SHA-256, taken as it is written
and compared before it is read back, learnt parameters checked finite once restored, and
one writer per run folder. Every fault is a `CheckpointError`, one line that names the
file and what to do.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

DIGESTS = "sha256.json"  # beside a run's final checkpoints: {seed_K/...: sha256}
LOCK = ".lock"  # in a run folder while a process writes it


class CheckpointError(RuntimeError):
    """A damaged, missing or mismatched checkpoint or record, or a run folder another
    process is writing: one line, raised before anything trains on it."""


def file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as source:
        for block in iter(lambda: source.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def folder_digests(folder: Path) -> dict[str, str]:
    """{path relative to `folder`: SHA-256} of every file under `folder`."""
    folder = Path(folder)
    return {str(path.relative_to(folder)): file_digest(path)
            for path in sorted(folder.rglob("*")) if path.is_file()}


def verify_digests(folder: Path, expected: dict[str, str], remedy: str) -> None:
    """A CheckpointError naming the first file under `folder` that is missing or whose
    SHA-256 is not `expected`'s (`remedy` says what to do)."""
    for name, digest in sorted(expected.items()):
        path = Path(folder) / name
        if not path.is_file():
            raise CheckpointError(f"{path} is missing from its checkpoint; {remedy}")
        if file_digest(path) != digest:
            raise CheckpointError(f"{path} is damaged (its SHA-256 is not the one written "
                                  f"with it); {remedy}")


def read_json(path: Path, remedy: str) -> dict:
    """The JSON object in `path`, or a CheckpointError naming it (`remedy` says what to do)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise CheckpointError(f"{path} is not readable JSON ({error}); {remedy}") from None


def check_finite(tree, where: Path, remedy: str) -> None:
    """A CheckpointError naming `where` if any float leaf of `tree` is NaN or infinite."""
    import jax

    for leaf in jax.tree.leaves(tree):
        array = np.asarray(leaf)
        if np.issubdtype(array.dtype, np.floating) and not np.isfinite(array).all():
            raise CheckpointError(f"{where} holds non-finite parameters; {remedy}")


def restore_checked(folder: Path, remedy: str, target=None):
    """The orbax checkpoint `folder` restored (onto `target`'s shardings, if given) and
    checked finite; a CheckpointError naming it where orbax fails or a value is not."""
    import orbax.checkpoint as ocp

    try:
        restored = ocp.StandardCheckpointer().restore(Path(folder).resolve(), target)
    except Exception as error:  # orbax's own errors: say which checkpoint, in one line
        first_line = str(error).splitlines()[0] if str(error) else ""
        raise CheckpointError(f"{folder} could not be restored ({type(error).__name__}: "
                              f"{first_line}); {remedy}") from None
    check_finite(restored, folder, remedy)
    return restored


@contextmanager
def run_folder_lock(folder: Path):
    """Hold `folder`'s lock while the block runs; a CheckpointError at once if another
    process holds it. The lock is the operating system's (flock): a killed process
    releases it, so a crash never leaves a folder locked."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    handle = open(folder / LOCK, "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise CheckpointError(f"{folder} is being written by {holder}; wait for it or pass "
                              f"--out elsewhere") from None
    try:
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}")
        handle.flush()
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()
