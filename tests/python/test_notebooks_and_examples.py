# SPDX-License-Identifier: BSD-3-Clause
"""Every notebook executes top to bottom, and every example script runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


NEEDS_DATA = {"map_preparation.ipynb"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, tmp_path, monkeypatch):
    if path.name in NEEDS_DATA:
        from conftest import data_dir

        data = data_dir()
        if data is None:
            pytest.skip("shared data not found: set DRONUMENT_DATA or place it at ../shared/data")
        monkeypatch.setenv("DRONUMENT_DATA", str(data.resolve()))
    notebook = nbformat.read(path, as_version=4)
    NotebookClient(
        notebook,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    ).execute()  # raises CellExecutionError at the first cell that fails
    code = [c for c in notebook.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), "a code cell did not run"
    assert any(c.get("outputs") for c in code), "the notebook shows nothing"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(path, tmp_path):
    result = subprocess.run(
        [sys.executable, str(path)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip()


def test_there_is_something_to_run():
    assert NOTEBOOKS and EXAMPLES
