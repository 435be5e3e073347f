"""Which imports may wait until they are needed: the one list.

Loading the plugin must stay cheap (pytest loads it in every session, with
or without stl tests), so a heavy third-party package is imported inside the
function that needs it, never at module load. Everything else, our own
modules included, is imported at the top of a module, where the import
graph can be read and checked for cycles (``tests/test_architecture.py``).

Two exceptions, each a list below:

* an own module that itself imports a heavy package at load: importing it is
  crossing the same boundary, so it waits too (:data:`HEAVY_MODULES`);
* the hooks' way into the pipeline: ``plugin.py`` loads only
  :data:`PLUGIN_MODULES`, and imports :data:`DEFERRED_BY_PLUGIN` inside the
  hooks that have an stl test or its result in hand. Those pull in the rest
  of the package (api, pipeline, harness, the stages, store, executor, stl,
  system, ...), which a session without stl tests never loads. Only
  ``plugin.py`` may defer them: it is the module pytest loads.
"""

from __future__ import annotations

#: third-party packages imported only inside functions
HEAVY_PACKAGES = frozenset({
    "numpy", "hypothesis", "rtamt", "antlr4", "yaml", "pybullet", "pybullet_data",
    "matplotlib", "scipy", "cmaes", "distributed",
})

#: our modules that import numpy at load (user-side helpers, not the pipeline)
HEAVY_MODULES = frozenset({"reduction"})

#: our modules loaded with the plugin: the hooks, the options and the marker
#: they check at start-up, the run state, and the little these import
PLUGIN_MODULES = frozenset({
    "plugin", "options", "marker", "state", "extras", "errors", "failures", "outcomes",
})

#: our modules plugin.py imports only inside hooks, at the first stl test
#: (or its result, or a hook that needs them: --cps-cluster, --cps-report)
DEFERRED_BY_PLUGIN = frozenset({"session", "report"})
