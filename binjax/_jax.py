"""Imported by every JAX-using subpackage: binjax's geometry and calibration run in float64."""

import os
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path:
    """Keep compiled XLA programs on disk so a second run skips compilation.

    Default location ``$XDG_CACHE_HOME/binjax/jax`` (``~/.cache/binjax/jax``). The CLI and
    the test suite turn it on; library users may call it once at start-up. JAX opens its
    persistent cache once per process, so without ``path`` a folder that is already
    configured (by the caller, or a test session) is kept and returned, not switched.
    """
    if path is None and jax.config.jax_compilation_cache_dir:
        return Path(jax.config.jax_compilation_cache_dir)
    if path is None:
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        path = Path(base) / "binjax" / "jax"
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    return path
