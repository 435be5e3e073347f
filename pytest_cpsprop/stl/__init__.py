"""STL properties: parsing and judging traces, with rtamt as an optional reference.

Why this package exists
-----------------------
A falsification run judges thousands of simulated traces against one Signal
Temporal Logic property.  rtamt is the usual reference for STL, but its
offline evaluator walks Python lists sample by sample (and its bounded
operators are O(N*w)), and its parser needs an antlr4 runtime that does not
import on Python 3.13.  This package

* parses every property with its own parser (``syntax``: rtamt's
  discrete-time syntax plus the forms users bring from other tools) into a
  small immutable node tree, which the plugin can inspect (identifiers,
  horizon) and rewrite (``Property.bounded``);
* compiles that tree into a numpy evaluator for every operator, with
  rtamt's discrete-time offline robustness reproduced value for value, except
  where rtamt is unsound (``iff``, ``xor``, NaN; see ``evaluate``);
* uses rtamt only where it is asked for (``backend="rtamt"``) and the
  differential tests, where it imports.

Neither numpy nor rtamt (nor antlr4) is imported at import time, and parsing
imports none of them: the pytest plugin imports this package when it loads,
and most test sessions never judge a trace.

In brief::

    prop = parse("always(x > 0 implies eventually[0:2](y > 0.5))")
    prop.identifiers            # ('x', 'y'): signals and parameters alike
    prop.horizon()              # inf; prop.bounded(10).horizon() == 12.0
    ev = prop.compile(0.01)     # backend "auto": the numpy engine
    ev.robustness({"x": xs, "y": ys})   # robustness at every sample

The modules, one job each (imports only go down this list's dependencies,
never in a cycle):

* ``ast`` -- the node tree (``Var`` ... ``Temporal``), ``walk``, ``to_text``;
* ``time_units`` -- the time units, exact seconds, bounds in samples;
* ``syntax`` -- the lexer and the precedence-climbing parser, with the
  caret messages and hints;
* ``rtamt_bridge`` -- rtamt, optional: loading it, the text it is handed,
  its tree read back into ours;
* ``kernels`` -- the O(N) numpy kernels of the temporal operators;
* ``evaluate`` -- the ``Evaluator``, the numpy engine and the rtamt path, with
  the semantics;
* ``property`` -- ``Property``: horizon, bounded, compile, ...;
* ``parser`` -- ``parse`` and the cached ``as_property``.

Everything public is importable from here, as it was from the single module
this package replaces.
"""

from __future__ import annotations

from .ast import Arith, Bounds, Compare, Const, Logic, Node, Not, Temporal, Var, to_text, walk
from .ast import _decimal_text as _decimal_text
from .evaluate import Evaluator
from .parser import as_property, parse
from .property import Property
from .rtamt_bridge import _load_rtamt as _load_rtamt
from .rtamt_bridge import rtamt_available as rtamt_available
from .rtamt_bridge import rtamt_problem as rtamt_problem
from .rtamt_bridge import rtamt_text as rtamt_text
from .rtamt_bridge import rtamt_tree as rtamt_tree
from .time_units import _exact_period as _exact_period

# Not in __all__ but re-exported (``name as name``): the private helpers that
# the tests and the differential test's formula generator use,
# ``_decimal_text``, ``_exact_period`` and ``_load_rtamt``, and the rtamt
# helpers the options and the differential tests use (``rtamt_available``,
# ``rtamt_problem``, ``rtamt_text``, ``rtamt_tree``).

__all__ = [
    "Arith",
    "Bounds",
    "Compare",
    "Const",
    "Evaluator",
    "Logic",
    "Node",
    "Not",
    "Property",
    "Temporal",
    "Var",
    "as_property",
    "parse",
    "to_text",
    "walk",
]
