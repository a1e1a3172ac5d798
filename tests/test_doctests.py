"""The Examples sections of the quaternion, kinematics and BVH modules run as doctests.

Every public function of these modules documents itself with a checkable example; this
runs them all, and fails when one is wrong, raises, or is lost (a module whose examples
stop being collected runs fewer than its floor below).
"""

from __future__ import annotations

import doctest
import inspect

import numpy as np
import pytest

from mocapcli.core import kinematics, quat
from mocapcli.io import bvh

#: Whitespace runs compare equal (array printing pads columns) and ``...`` elides output.
OPTIONFLAGS = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS

#: Fewest examples (``>>>`` lines) each module must run: a little under the count when
#: this test was written (120, 78 and 47), so that removing a function's examples, or a
#: change that makes doctest collect fewer of them, fails here.
MIN_EXAMPLES = {quat: 110, kinematics: 70, bvh: 40}

MODULES = list(MIN_EXAMPLES)


def public_functions(module) -> list[str]:
    """Functions defined in ``module`` whose names do not start with an underscore."""
    return [name for name, obj in vars(module).items()
            if inspect.isfunction(obj) and obj.__module__ == module.__name__
            and not name.startswith("_")]


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_examples_pass(module):
    result = doctest.testmod(module, optionflags=OPTIONFLAGS, extraglobs={"np": np},
                             report=False, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed " \
                               f"in {module.__name__} (the doctest report is above)"
    assert result.attempted >= MIN_EXAMPLES[module], (
        f"only {result.attempted} examples ran in {module.__name__}, expected at least "
        f"{MIN_EXAMPLES[module]}")


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_every_public_function_has_examples(module):
    functions = public_functions(module)
    assert len(functions) >= 9, functions   # the introspection found the module's API
    finder = doctest.DocTestFinder()
    missing = []
    for name in functions:
        doc = inspect.getdoc(getattr(module, name)) or ""
        tests = finder.find(getattr(module, name), name, module=module)
        if "\nExamples\n--------\n" not in doc or not any(t.examples for t in tests):
            missing.append(name)
    assert not missing, f"{module.__name__}: no Examples section with doctests in " \
                        f"{', '.join(missing)}"

