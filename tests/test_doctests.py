"""Docstring examples are documentation and tests (FiPy style): run them for the library modules.

Only modules whose docstrings hold at least one example are collected, so a module without one
does not count as a passing doctest test."""

import doctest
import importlib
import pkgutil

import pytest

import continuum
import harness
import validation


def _modules():
    for pkg in (continuum, harness, validation):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            yield info.name


def _with_examples() -> list[str]:
    out = []
    for name in sorted(_modules()):
        try:
            mod = importlib.import_module(name)
        except ImportError:  # an optional dependency (e.g. dask) of one module: not collected here
            continue
        if any(t.examples for t in doctest.DocTestFinder().find(mod)):
            out.append(name)
    return out


WITH_EXAMPLES = _with_examples()


def test_the_documented_modules_are_found():
    # the example-bearing modules of the three packages (33 of 107 when this filter was introduced); a
    # collection that finds none would make the parametrized test below vacuous
    assert len(WITH_EXAMPLES) >= 33, WITH_EXAMPLES


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    failed, attempted = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert attempted > 0 and failed == 0


#: The worked examples (FiPy's ``examples/`` style): each module docstring is the example and its test.
EXAMPLES = sorted((__import__("pathlib").Path(__file__).resolve().parents[1] / "examples").glob("*.py"))


def test_there_are_worked_examples():
    assert EXAMPLES, "examples/ holds no example"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_worked_example(path):
    """The example's docstring runs (it builds a model, solves it by two routes and checks they
    agree); run as a script it also plots."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"examples_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    failed, attempted = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert attempted > 0 and failed == 0
