import dataclasses
import json
from pathlib import Path

from ..errors import InputError
from ._html import markdown_to_html

MARKER = ".binjax-report"


@dataclasses.dataclass
class ExperimentResult:
    """What ``run`` returns: markdown text, figures, JSON-ready results and extra files.

    ``figures`` maps a file stem to a matplotlib Figure; ``files`` maps a file name to a
    function that writes it to a given path (e.g. a rerun ``.rrd`` recording); ``metrics``
    maps a headline figure's name to ``{"value": v, "paper": p or None, "unit": "..."}``
    (use ``metric``); ``results["config"]`` holds the config as JSON. ``run_files`` (name ->
    writer(path)) go into ``OUT/<name>/``, the run directory ``binjax export --from`` reads.
    """

    name: str
    markdown: str
    figures: dict
    results: dict
    files: dict = dataclasses.field(default_factory=dict)
    metrics: dict = dataclasses.field(default_factory=dict)
    run_files: dict = dataclasses.field(default_factory=dict)

    def summary(self) -> dict:
        """The experiment's ``results.json`` entry: experiment, config, metrics, details."""
        rest = {k: v for k, v in self.results.items() if k != "config"}
        return {
            "experiment": self.name,
            "config": self.results.get("config", {}),
            "metrics": self.metrics,
            **rest,
        }


def metric(value, unit: str, paper=None) -> dict:
    """One ``metrics`` entry: ours, the paper's (or None) and the unit."""
    value = None if value is None else float(value) if not isinstance(value, bool) else value
    return {"value": value, "paper": paper, "unit": unit}


def _table_md(rows: list[dict]) -> str:
    cols = list(rows[0])
    fmt = lambda v: f"{v:.6g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def table_md(rows: list[dict]) -> str:
    """A markdown table from a list of row dicts with the same keys."""
    return _table_md(rows)


def check_report_dir(out: Path) -> None:
    """Refuse an existing non-empty directory that binjax did not write (no marker file)."""
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MARKER).exists())):
        raise InputError(
            f"--out {out} exists and was not written by binjax reproduce; choose another"
            " directory (nothing was written)"
        )


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def summary_rows(entries: list) -> list[dict]:
    """The report's first table: every headline metric that has a paper figure beside it
    (``entries``: ``ExperimentResult`` or ``write_experiment``'s entries)."""
    rows = []
    for e in entries:
        name, metrics = (e.name, e.metrics) if isinstance(e, ExperimentResult) else (
            e["name"], e["summary"]["metrics"])  # fmt: skip
        for key, m in metrics.items():
            if m.get("paper") is not None:
                rows.append({"experiment": name, "metric": key, "binjax": _fmt(m["value"]),
                             "paper": _fmt(m["paper"]), "unit": m["unit"]})  # fmt: skip
    return rows


def git_commit() -> str | None:
    """The checkout's ``git rev-parse HEAD`` (None outside a checkout)."""
    import subprocess

    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip() or None  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None


def stamp(*, seed: int | None = None, wall_s: dict | None = None,
          commit: str | None = None) -> dict:  # fmt: skip
    """What produced a report: binjax's version and git commit (``commit``, read when the
    run started; None: read now, and None outside a checkout), the numeric libraries'
    versions, the seed and each experiment's wall time (s)."""
    import importlib.metadata as md

    from .. import __version__

    commit = commit or git_commit()
    versions = {}
    for pkg in ("jax", "numpy", "opencv-contrib-python-headless", "mrcal", "optimistix"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    return {"binjax": __version__, "git_commit": commit, "versions": versions, "seed": seed,
            "wall_s": dict(wall_s or {})}  # fmt: skip


RESUME_DIR = ".resume"  # OUT/.resume/<name>.json: what each experiment wrote, by fingerprint


def code_digest() -> str:
    """sha256 of binjax's source and shipped targets (every ``*.py`` of the package and
    ``calib_targets/*.yaml``, by relative path): what "the code is unchanged" means for
    ``--resume``."""
    import hashlib

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    files = sorted(root.rglob("*.py")) + sorted((root.parent / "calib_targets").glob("*.yaml"))
    for f in files:
        h.update(str(f.relative_to(root.parent)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def fingerprint(name: str, cfg, *, seed: int, code: str | None = None) -> str:
    """sha256 of what an experiment's result depends on: its name, its config (every field;
    a data folder by its files' names, sizes and modification times), the seed and
    ``code_digest``."""
    import hashlib

    def data(v):
        if isinstance(v, Path) and v.is_dir():
            return [[str(f.relative_to(v)), f.stat().st_size, f.stat().st_mtime_ns]
                    for f in sorted(v.rglob("*")) if f.is_file()]  # fmt: skip
        return str(v)

    conf = {f.name: data(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    body = {"name": name, "config": conf, "seed": seed, "code": code or code_digest()}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def write_experiment(out: Path, res: ExperimentResult, *, fingerprint: str | None = None,
                     wall_s: float | None = None) -> dict:  # fmt: skip
    """Write one experiment's figures, recordings and run directory under ``out`` (the
    report directory, which must be binjax's) and its resume entry
    (``out/.resume/<name>.json``); returns the entry: ``name``, ``markdown`` (its section,
    with the figure links), ``summary`` (its ``results.json`` entry), ``outputs`` (the files
    written, relative to ``out``), ``fingerprint``, ``wall_s``."""
    check_report_dir(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by binjax reproduce; files here are replaced on rerun\n")
    parts, outputs = [res.markdown.rstrip() + "\n"], []
    for stem, fig in res.figures.items():
        path = out / "figures" / f"{res.name}-{stem}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        parts.append(f"![{stem}](figures/{path.name})\n")
        outputs.append(f"figures/{path.name}")
    for name, write in res.files.items():
        write(out / f"{res.name}-{name}")
        parts.append(f"Recording: `{res.name}-{name}` (open it with `rerun`).\n")
        outputs.append(f"{res.name}-{name}")
    if res.run_files:
        run_dir = out / res.name
        run_dir.mkdir(exist_ok=True)
        for name, write in res.run_files.items():
            write(run_dir / name)
            outputs.append(f"{res.name}/{name}")
        parts.append(f"Run directory: `{res.name}/` (`binjax export --from` reads it).\n")
    entry = {"name": res.name, "markdown": "\n".join(parts), "summary": res.summary(),
             "outputs": outputs, "fingerprint": fingerprint, "wall_s": wall_s}  # fmt: skip
    (out / RESUME_DIR).mkdir(exist_ok=True)
    (out / RESUME_DIR / f"{res.name}.json").write_text(json.dumps(entry) + "\n")
    return entry


def resumable(out: Path, name: str, fingerprint: str) -> dict | None:
    """The entry ``write_experiment`` left in ``out`` for ``name``, if it has this
    ``fingerprint`` and every file it wrote is still there; else None (run it again)."""
    path = out / RESUME_DIR / f"{name}.json"
    try:
        entry = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if entry.get("fingerprint") != fingerprint:
        return None
    if not all((out / f).exists() for f in entry.get("outputs", [])):
        return None
    return entry


def write_index(out: Path, entries: list[dict], *, seed: int | None = None,
                resumed: tuple = (), commit: str | None = None) -> Path:  # fmt: skip
    """Write ``report.md`` (and the same as ``index.html``) and ``results.json`` from the
    experiments' entries (``write_experiment``), in order.

    ``report.md`` opens with the summary (``summary_rows``: binjax beside the paper for every
    headline metric that has a paper figure) and the stamp (``stamp``; experiments in
    ``resumed`` were found up to date, not rerun: their wall time is their run's; ``commit``:
    the checkout's commit when the run started, which the stamp names); then each
    experiment's section. ``results.json``: for one experiment ``{"experiment", "config",
    "metrics", ...}``; for several, ``{"experiments": {name: that}}``; both with ``stamp``.
    """
    wall = {e["name"]: e["wall_s"] for e in entries if e.get("wall_s") is not None}
    st = stamp(seed=seed, wall_s=wall, commit=commit) | {"resumed": list(resumed)}
    parts = ["# binjax reproduce\n"]
    rows = summary_rows(entries)
    if rows:
        parts.append("Summary: binjax beside the paper for every headline metric with a paper"
                     " figure (each experiment's section says which claims hold):\n")  # fmt: skip
        parts.append(_table_md(rows) + "\n")
    vers = ", ".join(f"{k} {v}" for k, v in st["versions"].items() if v)
    walls = ", ".join(f"{k} {v:.0f} s" for k, v in st["wall_s"].items())
    parts.append(f"binjax {st['binjax']} (commit {st['git_commit'] or 'unknown'}); {vers};"
                 f" seed {seed if seed is not None else '-'}" + (f"; wall time {walls}" if walls
                 else "") + (f"; up to date, not rerun: {', '.join(resumed)}" if resumed
                 else "") + ".\n")  # fmt: skip
    parts += [e["markdown"] for e in entries]
    text = "\n".join(parts)
    (out / "report.md").write_text(text)
    (out / "index.html").write_text(markdown_to_html(text))
    # one experiment: its entry; several: {"experiments": {name: entry}}
    if len(entries) == 1:
        body = dict(entries[0]["summary"])
    else:
        body = {"experiments": {e["name"]: e["summary"] for e in entries}}
    body["stamp"] = st
    (out / "results.json").write_text(json.dumps(body, indent=2) + "\n")
    return out / "report.md"


def write_report(
    out: Path, results: list[ExperimentResult], *, seed: int | None = None,
    wall_s: dict | None = None,
) -> Path:  # fmt: skip
    """Write every experiment (``write_experiment``) and then the report (``write_index``:
    ``report.md``, ``index.html``, ``results.json``; ``figures/*.png``) under ``out``.

    Args:
        out: the report directory (refused when it exists and binjax did not write it).
        results: the experiments' results, in order.
        seed: the PRNG seed they ran with; wall_s: experiment -> wall time (s).
    """
    check_report_dir(out)
    wall_s = wall_s or {}
    entries = [write_experiment(out, r, wall_s=wall_s.get(r.name)) for r in results]
    return write_index(out, entries, seed=seed)
