"""STL properties: parsing with rtamt, judging traces with numpy.

Why this package exists
-----------------------
A falsification run judges thousands of simulated traces against one Signal
Temporal Logic property.  rtamt is the reference for STL syntax and
semantics, but its offline evaluator walks Python lists sample by sample (and
its bounded operators are O(N*w)), which dominates the run time.  This package

* parses every property exactly once with rtamt
  (``rtamt.StlDiscreteTimeSpecification``) and turns rtamt's AST into a small
  immutable node tree of our own, which the plugin can inspect (identifiers,
  horizon) and rewrite (``Property.bounded``);
* compiles that tree into a numpy evaluator for the fragment that matters in
  practice, with rtamt's discrete-time offline robustness reproduced value
  for value;
* falls back to rtamt itself for everything else (``backend="auto"``) and says
  which operator forced the fallback.

Neither numpy nor rtamt is imported at import time: the pytest plugin
imports this package when it loads, and most test sessions never judge a
trace.

In brief::

    prop = parse("always(x > 0 implies eventually[0:2](y > 0.5))")
    prop.identifiers            # ('x', 'y'): signals and parameters alike
    prop.horizon()              # inf; prop.bounded(10).horizon() == 12.0
    ev = prop.compile(0.01)     # backend "auto": numpy here, rtamt otherwise
    ev.robustness({"x": xs, "y": ys})   # robustness at every sample

The modules, one job each (imports only go down this list's dependencies,
never in a cycle):

* ``ast`` -- the node tree (``Var`` ... ``Temporal``), ``walk``, ``to_text``;
* ``time_units`` -- the time units, exact seconds, bounds in samples;
* ``rtamt_bridge`` -- rtamt's lexer and parser: syntax checks with a caret and
  a hint, the rtamt quirks, the conversion of rtamt's tree into ours;
* ``kernels`` -- the O(N) numpy kernels of the temporal operators;
* ``evaluate`` -- the ``Evaluator``, the numpy engine and the rtamt path, with
  the semantics both reproduce;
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
from .time_units import _exact_period as _exact_period

# Not in __all__ but re-exported (``name as name``): the private helpers that
# the tests and the differential test's formula generator use,
# ``_decimal_text``, ``_exact_period`` and ``_load_rtamt``.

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
