"""One meta-test of the public API's argument conventions (STYLE.md, as dm_pix's api_test).

For every public function of every binjax subpackage: a PRNG argument is named ``key`` and
comes first; every argument with a default (an option) is keyword-only; every public name
has a docstring; ``__all__`` lists exactly the re-exported names.
"""

import importlib
import inspect

import pytest

SUBPACKAGES = [
    "binjax.base",
    "binjax.vision",
    "binjax.lie",
    "binjax.camera",
    "binjax.io",
    "binjax.targets",
    "binjax.detect",
    "binjax.calib",
    "binjax.experiments",
    "binjax.synth",
    "binjax.viz",
    "binjax.segment",
    "binjax.depth",
    "binjax.pick",
    "binjax.stereo",
    "binjax.runtime",
    "binjax.export",
    "binjax.joint",
    "binjax.texture",
    "binjax.classify",
    "binjax.recycle",
]


def _public_functions():
    for name in SUBPACKAGES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr)
            if inspect.isfunction(obj) or (callable(obj) and hasattr(obj, "__wrapped__")):
                yield f"{name}.{attr}", obj


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_all_lists_the_public_names(name):
    mod = importlib.import_module(name)
    public = {n for n in vars(mod) if not n.startswith("_")}
    submodules = {n for n in public if inspect.ismodule(getattr(mod, n))}
    assert set(mod.__all__) <= public
    assert public - set(mod.__all__) - submodules == set()


@pytest.mark.parametrize("qualname, fn", list(_public_functions()))
def test_argument_conventions(qualname, fn):
    assert inspect.getdoc(fn), f"{qualname} has no docstring"
    params = list(inspect.signature(fn).parameters.values())
    names = [p.name for p in params]
    if "key" in names:
        assert names[0] == "key", f"{qualname}: the PRNG key must come first"
    for p in params:
        if p.default is not inspect.Parameter.empty:
            assert p.kind is inspect.Parameter.KEYWORD_ONLY, (
                f"{qualname}: option {p.name!r} has a default and must come after '*'"
            )
