"""docs/tutorial.ipynb runs top to bottom (nbclient, a real kernel) with small budgets, so the
tutorial cannot rot: every cell executes without error and its last cell trains and loads a
run of a new partition."""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"


def test_the_tutorial_notebook_runs_top_to_bottom(tmp_path, monkeypatch):
    monkeypatch.setenv("MODBOT_TUTORIAL_EPISODES", "2")
    monkeypatch.setenv("MODBOT_TUTORIAL_STEPS", "300")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(notebook, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    last = notebook.cells[-1]
    text = "".join(o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
                   for o in last.outputs)
    assert "base" in text and "wrist" in text, text
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
