import dataclasses
import json
from pathlib import Path

from ..errors import InputError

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


def write_report(out: Path, results: list[ExperimentResult]) -> Path:
    """Write ``report.md``, ``results.json`` and ``figures/*.png`` under ``out``.

    ``results.json``: for one experiment ``{"experiment", "config", "metrics", ...}``; for
    several, ``{"experiments": {name: that}}``.
    """
    check_report_dir(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by binjax reproduce; files here are replaced on rerun\n")
    parts = ["# binjax reproduce\n"]
    for res in results:
        parts.append(res.markdown.rstrip() + "\n")
        for stem, fig in res.figures.items():
            path = out / "figures" / f"{res.name}-{stem}.png"
            fig.savefig(path, dpi=110, bbox_inches="tight")
            parts.append(f"![{stem}](figures/{path.name})\n")
        for name, write in res.files.items():
            write(out / f"{res.name}-{name}")
            parts.append(f"Recording: `{res.name}-{name}` (open it with `rerun`).\n")
        if res.run_files:
            run_dir = out / res.name
            run_dir.mkdir(exist_ok=True)
            for name, write in res.run_files.items():
                write(run_dir / name)
            parts.append(f"Run directory: `{res.name}/` (`binjax export --from` reads it).\n")
    (out / "report.md").write_text("\n".join(parts))
    # one experiment: its entry; several: {"experiments": {name: entry}}
    body = (
        results[0].summary()
        if len(results) == 1
        else {"experiments": {r.name: r.summary() for r in results}}
    )
    (out / "results.json").write_text(json.dumps(body, indent=2) + "\n")
    return out / "report.md"
