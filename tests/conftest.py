"""Shared pytest fixtures. binjax computes in float64: enable it before any test imports jax."""

from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)


@pytest.fixture
def realdata() -> Path:
    """The shared real-data folder (``<repo>/../shared/realdata``); skips the test if absent."""
    path = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
    if not path.is_dir():
        pytest.skip(f"real data not available: {path} does not exist")
    return path
