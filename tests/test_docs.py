"""The examples in the docstrings run and give what they show."""

import doctest

import warnings

import pytest

import mpcflow.colloid
import mpcflow.fluid
import mpcflow.poiseuille


@pytest.mark.parametrize("module", [mpcflow.fluid, mpcflow.poiseuille, mpcflow.colloid])
def test_docstring_examples(module):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = doctest.testmod(module, verbose=False)
    assert result.attempted > 0 and result.failed == 0


def test_the_type_stubs_name_what_the_engine_module_has():
    """python/mpcflow/_core.pyi (shipped with py.typed) lists every class, method and function of the
    compiled module, and nothing it lacks."""
    import ast
    import os

    import mpcflow._core as core

    path = os.path.join(os.path.dirname(mpcflow.fluid.__file__), "_core.pyi")
    assert os.path.isfile(os.path.join(os.path.dirname(path), "py.typed"))
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    stubbed = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            stubbed[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)} - {"__init__"}
        elif isinstance(node, ast.FunctionDef):
            stubbed[node.name] = None
    public = {n for n in dir(core) if not n.startswith("_")}
    assert set(stubbed) == public
    for name, methods in stubbed.items():
        if methods is not None:
            have = {m for m in dir(getattr(core, name)) if not m.startswith("_")}
            assert methods == have, name


ROOT = __import__("os").path.dirname(__import__("os").path.dirname(__import__("os").path.abspath(__file__)))


def _read(*parts):
    import os

    with open(os.path.join(ROOT, *parts), encoding="utf-8") as f:
        return f.read()


def test_the_architecture_page_names_every_module_and_the_step_in_the_engines_order():
    """docs/architecture.md against the code: the passes of Simulation::step_once in the order its
    doc comment gives (the one place the order is written), every module of the core and of the
    Python package named, and nothing named that does not exist."""
    import os
    import re

    page = _read("docs", "architecture.md")
    sim = _read("crates", "mpcflow-core", "src", "sim.rs")
    doc = sim[sim.index("fn step_once") - 2500:sim.index("fn step_once")]
    passes = re.findall(r"/// \d\. \*\*(\w+)\*\*", doc)
    assert len(passes) == 6, passes
    listed = re.findall(r"^\d\. \*\*(\w+)\*\*", page, flags=re.M)
    assert listed == passes
    # the step calls its passes in that order (shift is the grid's random shift)
    body = sim[sim.index("fn step_once"):]
    body = body[:body.index("\n    }\n")]
    calls = [m.split("_")[0] for m in re.findall(r"self\.(\w+)\(", body) if m.split("_")[0] in passes]
    assert calls == [p for p in passes if p != "shift"]
    lib = _read("crates", "mpcflow-core", "src", "lib.rs")
    core = set(re.findall(r"^pub(?:\(crate\))? mod (\w+);", lib, flags=re.M))
    table = set(re.findall(r"^\| `(\w+)` \|", page, flags=re.M))
    assert core <= table, core - table
    pkg = os.path.join(ROOT, "python", "mpcflow")
    python = {f[:-3] for f in os.listdir(pkg) if f.endswith(".py") and not f.startswith("_")}
    # subpackages (a folder with __init__.py) are named, and so is every module in them
    subs = [d for d in os.listdir(pkg) if os.path.isfile(os.path.join(pkg, d, "__init__.py"))]
    python |= set(subs)
    inner = {f[:-3] for d in subs for f in os.listdir(os.path.join(pkg, d))
             if f.endswith(".py") and not f.startswith("_")}
    named = set(re.findall(r"`(\w+)`", page))
    assert python | inner <= named, (python | inner) - named
    assert table <= core | python | inner, (table - core - python - inner)
