"""The optional packages, and the choices that need them.

The options and the marker check ``--cps-search=cmaes`` and
``--cps-stl-backend=rtamt`` when pytest starts, in every session, so the
names of the choices, the install hints and the checks live here, in a
module that imports nothing heavy: the search (``population``) and the STL
package (``stl.rtamt_bridge``) use the same ones once a test runs.
"""

from __future__ import annotations

import functools
import sys
import warnings
from importlib.util import find_spec

#: the searches a marker or ``--cps-search`` may name
SEARCHES = ("auto", "hypothesis", "cmaes", "random")

#: the STL evaluators ``--cps-stl-backend`` may name
BACKENDS = ("auto", "numpy", "rtamt")

CMAES_HINT = ("search='cmaes' needs the package cmaes: pip install "
              "'pytest-cpsprop[cmaes]'")

#: What to install for the rtamt backend, and where it works.
RTAMT_HINT = ("install it with `pip install 'pytest-cpsprop[rtamt]'` (rtamt's antlr4 4.7 "
              "runtime imports on Python 3.10-3.12 only), or use the numpy backend, "
              "which judges every property")


def cmaes_installed() -> bool:
    """Whether the package cmaes is installed: found, not imported (the
    search imports it when it runs)."""
    return find_spec("cmaes") is not None


@functools.lru_cache(maxsize=1)
def rtamt_problem() -> str | None:
    """Why rtamt cannot be imported here, or None when it can.

    Finding rtamt is not enough: its antlr4 runtime is installed on Python
    3.13 too and fails there on import, so this imports both; it is asked
    only where rtamt was chosen, and rtamt is then used anyway.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"antlr4.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"rtamt.*")
        try:  # rtamt first: without it, "No module named 'rtamt'" is the reason
            import rtamt  # noqa: F401, I001
            import antlr4  # noqa: F401
        except Exception as exc:  # ImportError, or whatever a broken install raises
            where = f"Python {sys.version_info.major}.{sys.version_info.minor}"
            return f"importing rtamt fails on {where} ({type(exc).__name__}: {exc})"
    return None
