"""experiments/notebooks/block_rollouts.ipynb runs top to bottom on CPU (nbclient), with a
tiny CPU-trained checkpoint (no run at OBJCTRL_NOTEBOOK_RUN), and draws both rollouts."""

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]


def test_rollout_notebook_runs_top_to_bottom(tmp_path, monkeypatch):
    monkeypatch.setenv("OBJCTRL_NOTEBOOK_RUN", str(tmp_path / "run"))
    monkeypatch.setenv("OBJCTRL_NOTEBOOK_OUT", str(tmp_path / "out"))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    notebook = nbformat.read(ROOT / "experiments" / "notebooks" / "block_rollouts.ipynb", 4)
    NotebookClient(notebook, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT)}}).execute()
    outputs = "".join(o.get("text", "") for cell in notebook.cells if cell.cell_type == "code"
                      for o in cell.outputs)
    assert "solved: True" in outputs  # the hand-written sequence solves configuration A
    assert "exp-single solved:" in outputs
    for name in ("scripted.png", "trained.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000
