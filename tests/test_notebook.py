"""The notebooks of experiments/pictures/notebooks/ run top to bottom on CPU (nbclient) and draw
their rollouts: block_rollouts.ipynb with the committed GPU-trained Block Fit policy,
franka_rollouts.ipynb with the committed CPU-trained Door policy."""

import json
import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from train.config import of_todays_configurations

ROOT = Path(__file__).resolve().parents[1]


def executed_outputs(name: str, out: Path, monkeypatch) -> str:
    """The printed text of notebook `name` run top to bottom, its pictures under `out`."""
    monkeypatch.setenv("OBJCTRL_NOTEBOOK_OUT", str(out))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    notebook = nbformat.read(ROOT / "experiments" / "pictures" / "notebooks" / name, 4)
    NotebookClient(notebook, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT)}}).execute()
    return "".join(o.get("text", "") for cell in notebook.cells if cell.cell_type == "code"
                   for o in cell.outputs)


def test_rollout_notebook_runs_top_to_bottom(tmp_path, monkeypatch):
    """The hand-written sequence solves Block Fit's configuration A, and so does the
    committed 3-Exp-Single policy's mode where it was trained on today's layouts (a policy
    of older layouts still draws its rollout)."""
    outputs = executed_outputs("block_rollouts.ipynb", tmp_path / "out", monkeypatch)
    assert "hand-written: solved in" in outputs
    assert "exp-single: " in outputs
    policy = ROOT / "experiments" / "artifacts" / "policies" / "blockfit_gpu_exp-single"
    if of_todays_configurations(json.loads((policy / "results.json").read_text())):
        assert "exp-single: solved in" in outputs
    for name in ("scripted.png", "trained.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000


def test_franka_notebook_runs_top_to_bottom(tmp_path, monkeypatch):
    """Both Franka tasks' hand-written sequences solve their test-large configuration, and
    the committed CPU-trained policy runs, each one jitted rollout with its picture."""
    outputs = executed_outputs("franka_rollouts.ipynb", tmp_path / "out", monkeypatch)
    assert "Door C, hand-written: solved in" in outputs
    assert "Hex-Screw x1.5, hand-written: solved in" in outputs
    assert "exp-single (CPU-trained, sampled): " in outputs and "samples: train" in outputs
    for name in ("door_scripted.png", "hexscrew_scripted.png", "franka_trained.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000
