"""The kept policies' manifest (experiments/plan/artifacts.py): the committed one lists every
file of every kept policy with its SHA-256 and size, and each policy's command trains
the config its record holds."""

import dataclasses
import json
import shlex

from experiments.plan import artifacts
from tasks import physics
from train.cli import parse_overrides
from train.config import RUN_OPTION_KEYS, make_config


def test_the_committed_manifest_is_the_kept_policies_byte_for_byte():
    committed = json.loads(artifacts.MANIFEST.read_text())
    assert committed == artifacts.manifest(), (
        "the kept policies changed: run python -m experiments.plan.artifacts and commit it")


def test_each_kept_policys_command_trains_its_recorded_config(monkeypatch):
    """Each kept policy's command makes its recorded config, on a machine with the physics
    it names (a Warp policy's command here as where warp-lang is installed)."""
    monkeypatch.setattr(physics, "warp_installed", lambda: True)
    for name, entry in json.loads(artifacts.MANIFEST.read_text()).items():
        words = shlex.split(entry["command"])
        assert words[:3] == ["python", "-m", "train"], name
        flag = lambda key: words[words.index(key) + 1]
        pairs = [words[i + 1] for i, word in enumerate(words) if word == "--set"]
        config = make_config(flag("--task"), flag("--method"), flag("--preset"),
                             parse_overrides(pairs), seeds=int(flag("--seeds")))
        recorded = json.loads((artifacts.POLICIES / name / "results.json").read_text())["config"]
        made = json.loads(json.dumps(dataclasses.asdict(config)))
        # a key newer than the record trained at its default, which the command leaves; an
        # older record's run options (checkpoint_every) are no config keys
        assert {key: made[key] for key in recorded if key not in RUN_OPTION_KEYS} == {
            key: value for key, value in recorded.items() if key not in RUN_OPTION_KEYS}, name
