"""The house: every module's imports (read from its AST, lazy ones included) go only down the
layer table of ``docs/architecture.md``, through public names, with no package cycle; the
runtime and the base stay free of JAX.

Run ``python tests/test_architecture.py`` for the figures (edges, cycles, upward and private
imports, the largest module).
"""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "binjax"

# package -> floor; a package may import its own floor's packages (no cycle) and floors below.
LAYERS = {
    "errors": 0,
    "_jax": 0,
    "base": 1,
    "vision": 1,
    "lie": 2,
    "camera": 2,
    "targets": 2,
    "runtime": 2,
    "io": 3,
    "detect": 3,
    "segment": 3,
    "texture": 3,
    "stereo": 3,
    "calib": 4,
    "depth": 4,
    "pick": 4,
    "synth": 5,
    "joint": 5,
    "classify": 5,
    "recycle": 5,
    "viz": 5,
    "experiments": 6,
    "export": 6,
    "cli": 7,
}
# the package root's one private module, imported for its side effect (float64 everywhere)
SHARED_PRIVATE = {"binjax._jax"}
# third-party imports allowed in the deployable runtime and the base (no JAX)
RUNTIME_THIRD_PARTY = {"numpy", "cv2"}
BASE_THIRD_PARTY = {"numpy"}
MAX_MODULE_LINES = 700


def _module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "binjax" else None


def _imports(path: Path, root: Path) -> list[tuple[str, int]]:
    """Absolute module names imported by ``path`` (``from a import b`` gives ``a`` and ``a.b``)."""
    me = _module_name(path, root)
    pkg_parts = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[: len(pkg_parts) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((mod, node.lineno))
            out += [(f"{mod}.{a.name}", node.lineno) for a in node.names]
    return out


def _is_module(name: str, root: Path) -> bool:
    p = root.parent / Path(*name.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def survey(root: Path = ROOT) -> dict:
    """The import graph between binjax's packages and what breaks the layer rules."""
    edges: dict[tuple[str, str], int] = {}
    upward, private, unknown, third = [], [], set(), {}
    largest = (0, "")
    for path in sorted(root.rglob("*.py")):
        me = _module_name(path, root)
        src_pkg = _package(me)
        n_lines = len(path.read_text().splitlines())
        largest = max(largest, (n_lines, str(path.relative_to(root.parent))))
        for name, line in _imports(path, root):
            top = name.split(".")[0]
            if top != "binjax":
                third.setdefault(src_pkg, set()).add(top)
                continue
            dst_pkg = _package(name)
            if dst_pkg is None or dst_pkg == src_pkg or not _is_module(name, root):
                continue
            if src_pkg not in LAYERS or dst_pkg not in LAYERS:
                unknown.add(src_pkg if src_pkg not in LAYERS else dst_pkg)
                continue
            edges[(src_pkg, dst_pkg)] = edges.get((src_pkg, dst_pkg), 0) + 1
            where = f"{path.relative_to(root.parent)}:{line} imports {name}"
            if LAYERS[dst_pkg] > LAYERS[src_pkg]:
                upward.append(where)
            below_pkg = name.split(".")[2:]
            if name not in SHARED_PRIVATE and any(p.startswith("_") for p in below_pkg):
                private.append(where)
    return {
        "edges": edges,
        "cycles": _cycles(edges),
        "upward": upward,
        "private": private,
        "unknown": sorted(unknown),
        "third_party": third,
        "largest": largest,
    }


def _cycles(edges) -> list[list[str]]:
    """Strongly connected components with more than one package (Tarjan)."""
    graph: dict[str, list[str]] = {}
    for a, b in edges:
        graph.setdefault(a, []).append(b)
        graph.setdefault(b, [])
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def house():
    return survey()


def test_every_package_has_a_floor(house):
    assert house["unknown"] == [], f"add these packages to LAYERS: {house['unknown']}"


def test_imports_only_go_down(house):
    assert house["upward"] == [], "\n".join(house["upward"])


def test_no_package_cycle(house):
    assert house["cycles"] == [], house["cycles"]


def test_no_private_cross_package_import(house):
    assert house["private"] == [], "\n".join(house["private"])


def test_runtime_vision_and_base_import_no_jax(house):
    third = house["third_party"]
    stdlib = set(sys.stdlib_module_names)
    assert set(third.get("runtime", ())) - stdlib <= RUNTIME_THIRD_PARTY
    assert set(third.get("base", ())) - stdlib <= BASE_THIRD_PARTY
    assert set(third.get("vision", ())) - stdlib <= RUNTIME_THIRD_PARTY
    runtime_edges = {b for a, b in house["edges"] if a == "runtime"}
    assert runtime_edges <= {"base", "errors", "vision"}, runtime_edges
    vision_edges = {b for a, b in house["edges"] if a == "vision"}
    assert vision_edges <= {"base", "errors"}, vision_edges


def test_no_module_over_700_lines(house):
    n, path = house["largest"]
    assert n <= MAX_MODULE_LINES, f"{path} has {n} lines; split it along its sections"


def test_the_survey_sees_a_planted_violation(tmp_path):
    """The checker itself: an upward, a private and a cyclic import in a toy tree are found."""
    pkg = tmp_path / "binjax"
    for name, body in {
        "__init__.py": "",
        "lie/__init__.py": "from ..calib import x\n",  # upward (2 -> 4) and a cycle
        "calib/__init__.py": "from ..lie._so3 import R\n",  # private
        "lie/_so3.py": "R = 1\n",
    }.items():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        (pkg / name).write_text(body)
    s = survey(pkg)
    assert len(s["upward"]) == 1 and "lie/__init__.py" in s["upward"][0]
    assert len(s["private"]) >= 1 and "calib/__init__.py" in s["private"][0]
    assert s["cycles"] == [["calib", "lie"]]


if __name__ == "__main__":
    s = survey(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT)
    print(f"package edges {len(s['edges'])}")
    for (a, b), n in sorted(s["edges"].items()):
        print(f"  {a} -> {b} ({n})")
    print(f"cycles {len(s['cycles'])}: {s['cycles']}")
    print(f"upward imports {len(s['upward'])}")
    print("\n".join("  " + u for u in s["upward"]))
    print(f"private cross-package imports {len(s['private'])}")
    print("\n".join("  " + u for u in s["private"]))
    print(f"largest module {s['largest'][1]} ({s['largest'][0]} lines)")
