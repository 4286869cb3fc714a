"""Output folders of the CLI: refuse to overwrite, write whole or not at all, never touch input.

- An ``--out`` that is, holds or lies inside any of the command's inputs (files, folders, the
  folders of glob patterns) is refused before anything runs, ``--force`` or not.
- A non-empty ``--out`` is replaced only with ``--force`` and only when binjax wrote it: the
  folder holds the marker file ``.binjax-output`` that every write leaves.
- Everything is written into a temporary sibling first and moved into place whole.
"""

import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from ..base import check_not_input
from ..errors import InputError

MARKER = ".binjax-output"


def _check_writable(outdir: Path) -> None:
    """InputError now, not after the work, when no folder can be made beside ``outdir``."""
    anc = Path(outdir).absolute().parent
    while not anc.exists():
        anc = anc.parent
    try:
        Path(tempfile.mkdtemp(prefix=".binjax-probe.", dir=anc)).rmdir()
    except OSError as err:
        raise InputError(
            f"--out {outdir}: cannot write in {anc} ({err.strerror}); choose a writable folder"
            " (nothing was computed)"
        ) from err


def prepare_outdir(outdir: Path, *, force: bool, inputs: Iterable = ()) -> None:
    """Refuse an OUTDIR that touches an input, or an existing non-empty one unless ``force``
    and binjax wrote it (its ``MARKER``); nothing is written."""
    check_not_input(outdir, inputs)
    _check_writable(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"--out {outdir} exists and is not a directory")
    if outdir.is_dir() and any(outdir.iterdir()):
        if not force:
            raise InputError(
                f"--out {outdir} already holds files; choose a new directory or pass --force to"
                " replace it"
            )
        if not (outdir / MARKER).is_file():
            raise InputError(
                f"--out {outdir} holds files binjax did not write (no {MARKER} marker), so"
                " --force will not delete them; choose another directory or empty it yourself"
            )


def write_outdir(
    outdir: Path, files: dict[str, callable], *, force: bool, inputs: Iterable = ()
) -> None:
    """Write every file into a temporary sibling directory (with the marker), then move it
    into place whole."""
    prepare_outdir(outdir, force=force, inputs=inputs)
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.", dir=outdir.parent))
    try:
        for name, write in files.items():
            write(tmp / name)
        (tmp / MARKER).write_text("written by binjax; --force may replace this folder\n")
        if outdir.exists():
            shutil.rmtree(outdir)
        tmp.rename(outdir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
