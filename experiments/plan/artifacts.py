"""The manifest of the kept policies (`experiments/artifacts/policies/manifest.json`): for
each kept policy, every file's SHA-256 and size, the code revision that trained it and a
command that trains it again (`train_command`), so that a policy in the tree can be
checked byte for byte and traced to how it was made. `python -m experiments.plan.artifacts`
writes it; `tests/test_artifacts.py` holds the committed one against the tree.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

from experiments import EVIDENCE, policies_beside
from train.integrity import folder_digests

POLICIES = policies_beside(EVIDENCE)
MANIFEST = POLICIES / "manifest.json"
SIZES = ("num_envs", "num_steps", "num_minibatches", "total_env_steps")  # always set


def train_command(config: dict) -> str:
    """`python -m train` for the run whose recorded config is `config`: the task, method,
    seeds and physics, and under the cpu preset a `--set` for its batch sizes and for every
    other value the preset does not give (`train.config.make_config`, built with this
    machine's physics: the recorded one is always named, and may be absent here)."""
    from train.config import RUN_OPTION_KEYS, make_config

    sizes = {key: config[key] for key in SIZES}
    base = make_config(config["task"], config["method"], "cpu", **sizes)
    sets = [f"{key}={value}" for key, value in sorted(config.items())
            if key not in ("task", "method", "seeds", "task_settings", *RUN_OPTION_KEYS)
            and (key in SIZES + ("impl",) or getattr(base, key) != value)]
    sets += [f"task.{key}={value}" for key, value in sorted(config["task_settings"].items())
             if base.task_settings.get(key) != value]
    return shlex.join(["python", "-m", "train", "--task", config["task"], "--method",
                       config["method"], "--preset", "cpu", "--seeds", str(config["seeds"]),
                       *(part for pair in sets for part in ("--set", pair))])


def policy_entry(folder: Path) -> dict:
    """One kept policy's manifest entry: its files' SHA-256 and bytes, its record's
    revision and the command that trains it again."""
    record = json.loads((folder / "results.json").read_text())
    digests = folder_digests(folder)
    return {"revision": record.get("revision"), "command": train_command(record["config"]),
            "files": {name: {"sha256": digest, "bytes": (folder / name).stat().st_size}
                      for name, digest in digests.items()}}


def manifest(policies: Path = POLICIES) -> dict:
    """{policy folder name: `policy_entry`} of every kept policy under `policies`."""
    return {folder.name: policy_entry(folder)
            for folder in sorted(p for p in policies.iterdir() if p.is_dir())}


def write_manifest(policies: Path = POLICIES) -> Path:
    """Write `manifest(policies)` as `policies/manifest.json`; its path."""
    path = policies / MANIFEST.name
    path.write_text(json.dumps(manifest(policies), indent=1, sort_keys=True) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    from train.cli import entry_parser

    parser = entry_parser("experiments.plan.artifacts", __doc__)
    parser.add_argument("policies", nargs="?", type=Path, default=POLICIES,
                        help=f"a folder of kept policies (default {POLICIES})")
    print(write_manifest(parser.parse_args(argv).policies))
    return 0


if __name__ == "__main__":
    sys.exit(main())
