"""Docstring examples are documentation and tests (FiPy style): run them for the library modules."""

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


@pytest.mark.parametrize("name", sorted(_modules()))
def test_docstring_examples(name):
    try:
        mod = importlib.import_module(name)
    except ImportError as exc:  # an optional dependency (e.g. dask) of one module
        pytest.skip(f"{name} not importable here: {exc}")
    failed, _ = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert failed == 0
