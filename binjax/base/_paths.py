"""Paths a command reads and writes: an output never overlaps an input (stdlib only)."""

import glob
from collections.abc import Iterable
from pathlib import Path

from ..errors import InputError

_WILDCARDS = "*?["


def input_paths(inputs: Iterable) -> list[Path]:
    """The resolved paths behind a command's inputs: plain paths, and for a glob pattern its
    matches and the folder of its fixed prefix. ``None`` entries are skipped; nested lists
    (``action="append"`` options) are flattened."""
    out: list[Path] = []
    for x in inputs:
        if x is None:
            continue
        if isinstance(x, list | tuple):
            out += input_paths(x)
            continue
        s = str(x)
        cut = min((s.index(c) for c in _WILDCARDS if c in s), default=None)
        if cut is None:
            out.append(Path(s))
            continue
        out += [Path(p) for p in glob.glob(s)]
        out.append(Path(s[:cut]).parent if not s[:cut].endswith("/") else Path(s[:cut]))
    return [p.resolve() for p in out]


def check_not_input(outdir: Path, inputs: Iterable, *, option: str = "--out") -> None:
    """Refuse an output that is, holds or lies inside one of ``inputs`` (nothing written)."""
    o = Path(outdir).resolve()
    for p in input_paths(inputs):
        if o == p or o in p.parents or p in o.parents:
            how = "is" if o == p else ("holds" if o in p.parents else "lies inside")
            raise InputError(
                f"{option} {outdir} {how} the input {p}; write the output to another folder"
                " (nothing was written)"
            )
