"""Shared pytest fixtures. binjax computes in float64: enable it before any test imports jax."""

import os
from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)
# Identical programs compiled by different jit wrappers (and by CLI subprocesses) are reused.
# One folder per pytest-xdist worker: JAX writes cache entries without a lock, so two
# processes must not share one (a reader could meet a half-written entry).
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "main")
_CACHE = Path(__file__).resolve().parents[1] / ".pytest_cache" / f"jax-{_WORKER}"
_CACHE.mkdir(parents=True, exist_ok=True)
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)


# pytest-xdist (``-n``, ``--dist loadgroup`` in pyproject.toml): a worker runs a whole module
# (so a module-scoped fixture is built once), except the modules below, whose tests stand
# alone and spread over the workers; tests that read the same session fixture's run share one
# worker through an explicit ``xdist_group`` (the quick reproductions, the rendered captures).
_SPREAD = {"test_notebooks"}
# the slowest groups first, so no worker is left with one of them at the end
_FIRST = ("test_notebooks", "hema-cobra", "hema-scara", "test_dualarm_experiment", "joint",
          "faibish", "capture-fixed800", "test_stereo_plane", "test_synth_calib",
          "test_hema_experiments", "test_sweep")  # fmt: skip


def _group(item) -> str:
    m = item.get_closest_marker("xdist_group")
    if m is not None:
        return m.args[0] if m.args else m.kwargs["name"]
    return item.module.__name__.rsplit(".", 1)[-1]


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per core, at most 4 (each holds a JAX process and its
    notebook kernels; more buys little on the suite's few long groups)."""
    return max(1, min(os.cpu_count() or 1, 4))


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.module.__name__.rsplit(".", 1)[-1]
        if item.get_closest_marker("xdist_group") is None and name not in _SPREAD:
            item.add_marker(pytest.mark.xdist_group(_group(item)))
    rank = {g: i for i, g in enumerate(_FIRST)}
    items.sort(key=lambda it: rank.get(_group(it), len(rank)))  # stable: file order otherwise


@pytest.fixture(scope="session")
def reproduce_quick(tmp_path_factory):
    """``get(name)``: the report directory of ``binjax reproduce NAME --quick`` (key 0),
    run once per session for each experiment: the tests that read the same quick run (its
    claims, the end-to-end export -> serve) share it instead of running it again."""
    done: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in done:
            from binjax.cli import main

            out = tmp_path_factory.mktemp(f"reproduce-{name}") / "reports"
            assert main(["reproduce", name, "--quick", "--out", str(out)]) == 0
            done[name] = out
        return done[name]

    return get


@pytest.fixture(scope="session")
def synth_capture(tmp_path_factory):
    """``get(rig)``: the folder of ``binjax synth calib --target chessboard_9x6_25mm --n 16
    --seed 2 --rig RIG --encoder-noise 0.002 0.02`` (arm6), rendered once per session for
    each rig: the hand-eye and the joint command-line tests read the same capture."""
    done: dict[str, Path] = {}

    def get(rig: str) -> Path:
        if rig not in done:
            from binjax.cli import main

            out = tmp_path_factory.mktemp(f"capture-{rig}") / "syn"
            argv = ["synth", "calib", "--target", "chessboard_9x6_25mm", "--n", "16",
                    "--seed", "2", "--rig", rig, "--encoder-noise", "0.002", "0.02",
                    "--out", str(out)]  # fmt: skip
            assert main(argv) == 0
            done[rig] = out
        return done[rig]

    return get


@pytest.fixture(scope="session")
def faibish_quick():
    """``binjax.experiments.faibish.run(QUICK, key 0)``, once per session: its claims tests
    (tests/test_faibish.py) and the line served end to end (tests/test_sorting_runtime.py,
    the same xdist group) read the same run."""
    import jax

    from binjax.experiments import faibish

    return faibish.run(faibish.QUICK, key=jax.random.key(0), progress=False)


@pytest.fixture
def realdata() -> Path:
    """The shared real-data folder (``<repo>/../shared/realdata``); skips the test if absent."""
    path = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
    if not path.is_dir():
        pytest.skip(f"real data not available: {path} does not exist")
    return path


@pytest.fixture
def strict_dtype_promotion():
    """Run a test under ``jax_numpy_dtype_promotion="strict"``: no implicit int / float / bool
    mixing anywhere in the code it calls. Modules opt in with
    ``pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")``."""
    with jax.numpy_dtype_promotion("strict"):
        yield


@pytest.fixture(autouse=True, scope="module")
def _release_memory_after_each_module():
    """One process runs the whole suite: after each test module, close its figures and drop
    JAX's in-memory compiled programs (the persistent cache above serves them again), so the
    process does not grow with every module."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
    jax.clear_caches()
