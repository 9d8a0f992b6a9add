"""The examples in the docstrings run and print what they say (``doctest``), for a set of
modules that import with the core and ``sim`` dependencies only: the suite does not import
optional modules (MuJoCo, Pinocchio, Dask) at collection to find doctests."""
from __future__ import annotations

import doctest
import importlib

import pytest

DOCTEST_MODULES = ["pidac.blocks.encoder", "pidac.paper.html"]


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    r = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert r.attempted > 0, f"{name} has no doctest"
    assert r.failed == 0


def test_a_wrong_example_fails():
    def f():
        """>>> 1 + 1
        3
        """
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(verbose=False)
    for t in finder.find(f, "f", globs={}):
        runner.run(t, out=lambda s: None)
    assert runner.failures == 1
