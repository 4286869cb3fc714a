"""Execute every notebook in ``notebooks/`` top to bottom (quick mode, ``BINJAX_QUICK=1``)."""

import sys
from pathlib import Path

import jax
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))


@pytest.mark.slow
@pytest.mark.parametrize("path", PATHS, ids=[p.name for p in PATHS])
def test_notebook_runs(path, monkeypatch, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from jupyter_client.kernelspec import KernelSpecManager

    # the "python3" kernel must be this interpreter (the venv's): jupyter_client swaps a
    # bare "python" in the kernelspec for sys.executable
    argv0 = KernelSpecManager().get_kernel_spec("python3").argv[0]
    assert argv0 in ("python", "python3", sys.executable), argv0
    monkeypatch.setenv("BINJAX_QUICK", "1")
    monkeypatch.setenv("BINJAX_OUT", str(tmp_path))  # where the notebook writes files
    # the kernel keeps its compiled programs in the session's cache (tests/conftest.py), so
    # a notebook whose quick config has a test's shapes reuses what that test compiled
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", jax.config.jax_compilation_cache_dir)
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, "commit it stripped"
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
    )
    client.execute()
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.outputs
        if o.get("output_type") == "error"
    ]
    assert not errors
