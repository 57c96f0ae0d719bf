"""The examples in the docstrings run, module by module, and give what they say."""

import doctest
import importlib
import pkgutil

import occgrid_ism
import pytest

#: Every module but the executables and the compiled kernels' definitions.
MODULES = sorted(m.name for m in pkgutil.walk_packages(occgrid_ism.__path__, 'occgrid_ism.')
                 if not m.name.startswith(('occgrid_ism.nodes', 'occgrid_ism.tools'))
                 and not m.name.endswith('._numba'))


def test_there_are_examples_to_run():
    examples = sum(len(t.examples) for m in MODULES
                   for t in doctest.DocTestFinder().find(importlib.import_module(m)))
    assert examples >= 10


@pytest.mark.parametrize('name', MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f'{result.failed} of {result.attempted} examples failed in {name}'
