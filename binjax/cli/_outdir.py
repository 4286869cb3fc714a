"""Output folders of the CLI: refuse to overwrite, write whole or not at all."""

import shutil
import tempfile
from pathlib import Path

from ..errors import InputError


def prepare_outdir(outdir: Path, *, force: bool) -> None:
    """Refuse to touch an existing, non-empty OUTDIR unless ``force``; nothing is written."""
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"--out {outdir} exists and is not a directory")
    if outdir.is_dir() and any(outdir.iterdir()) and not force:
        raise InputError(
            f"--out {outdir} already holds files; choose a new directory or pass --force to"
            " replace it"
        )


def write_outdir(outdir: Path, files: dict[str, callable], *, force: bool) -> None:
    """Write every file into a temporary sibling directory, then move it into place whole."""
    prepare_outdir(outdir, force=force)
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.", dir=outdir.parent))
    try:
        for name, write in files.items():
            write(tmp / name)
        if outdir.exists():
            shutil.rmtree(outdir)
        tmp.rename(outdir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
