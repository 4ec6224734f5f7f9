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
