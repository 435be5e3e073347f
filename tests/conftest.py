"""Shared fixtures of the plugin's own test suite.

Most tests run pytest inside pytest (``pytester``) against a small project
made of the toy tank system in ``toy_plant.py`` plus a test file.
"""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path

# pytester's in-process runs drop the modules first imported inside them; numpy
# refuses to be imported twice in one process, so the heavy dependencies are
# imported here, once, for the whole suite. (Import hygiene of the plugin
# itself is tested in subprocesses.)
import hypothesis  # noqa: F401
import numpy  # noqa: F401
import pytest
import yaml  # noqa: F401

# The plugin defers its pipeline to the first stl test, which here is often
# inside an in-process run: imported here instead, the pipeline is one copy
# for the whole suite, and a test that patches one of its modules patches the
# one the next run uses (tests/test_architecture.py checks the product itself
# with stl tests run twice under pytester in a fresh interpreter).
import pytest_cpsprop.session  # noqa: F401

# rtamt is optional (the extra `rtamt`); its antlr4 4.7 runtime imports the
# deprecated typing.io, which is gone on Python 3.13. Where it does not import,
# the tests that need it skip (see pytest_cpsprop.stl.rtamt_problem).
with warnings.catch_warnings(), contextlib.suppress(ImportError):
    warnings.simplefilter("ignore", DeprecationWarning)
    import rtamt  # noqa: F401

HERE = Path(__file__).parent
TOY = (HERE / "toy_plant.py").read_text(encoding="utf-8")

TOY_CONFTEST = '''
import pytest
from toy_plant import tank_system, ReducedTank, WrongTank

@pytest.fixture
def tank():
    return tank_system(patched=False)

@pytest.fixture
def patched_tank():
    return tank_system(patched=True)

@pytest.fixture
def wrong_tank():
    return tank_system(patched=False, stand_in=WrongTank)

@pytest.fixture
def wrong_patched_tank():
    return tank_system(patched=True, stand_in=WrongTank)

@pytest.fixture
def bare_tank():
    return tank_system(patched=False, stand_in=None)
'''


@pytest.fixture
def toy(pytester: pytest.Pytester) -> pytest.Pytester:
    """A pytester project with the toy tank system and its fixtures."""
    pytester.makepyfile(toy_plant=TOY)
    pytester.makeconftest(TOY_CONFTEST)
    pytester.syspathinsert()
    return pytester
