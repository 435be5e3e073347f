"""The exceptions a failing stl test raises, one class per kind of failure.

They are assertion errors, so pytest reports a violated property as a
failure (not an error), and each kind has its own class, so a known bug can
be documented precisely: ``@pytest.mark.xfail(raises=ConfirmedViolation,
strict=True)`` expects exactly a confirmed violation.

The plugin's one warning is here too, among the light modules the plugin
loads in every session, so that a ``filterwarnings`` entry naming it does
not import the pipeline.
"""

from __future__ import annotations

import pytest

from .outcomes import Kind


class CpspropWarning(pytest.PytestWarning):
    """Something the plugin noticed that does not stop the run (a corrupt store file)."""


class PropertyViolation(AssertionError):
    """An stl test failed: the message is the full, human-readable report."""


class ConfirmedViolation(PropertyViolation):
    """Violated on the surrogate and confirmed on the full model.

    ``@pytest.mark.xfail(raises=ConfirmedViolation, strict=True)`` documents a
    known bug: the test is expected to fail exactly this way.
    """


class SurrogateMismatch(PropertyViolation):
    """The surrogate violates the property where the full model does not."""


class MissedViolation(PropertyViolation):
    """The full model violates the property where the surrogate is satisfied."""


class FullModelFault(PropertyViolation):
    """A surrogate violation whose full-model run crashed or timed out."""


class SurrogateOnlyViolation(PropertyViolation):
    """Violated on the surrogate; the full model was not run."""


class UndecidedVerdict(PropertyViolation):
    """Satisfied on the surrogate, but some configurations satisfy it by less
    than the surrogate's error and were not checked on the full model: the
    plugin cannot tell (raise ``escalate_budget``, or improve the stand-in)."""


class CheckError(Exception):
    """The check itself could not be done (bad input, a crashing simulator):
    raised at setup, so the test is an error, not a failure."""


#: the exception of each failing kind
FAILURES: dict[Kind, type[PropertyViolation]] = {
    Kind.CONFIRMED: ConfirmedViolation,
    Kind.MISMATCH: SurrogateMismatch,
    Kind.MISSED_VIOLATION: MissedViolation,
    Kind.FULL_ERROR: FullModelFault,
    Kind.SURROGATE_ONLY: SurrogateOnlyViolation,
    Kind.UNDECIDED: UndecidedVerdict,
}
