"""The exception and warning classes: one base each, errors by cause on builtin types."""

from __future__ import annotations

import inspect
import warnings

import pytest

import liftedilc
from liftedilc import errors

CLASSES = [obj for _, obj in inspect.getmembers(errors, inspect.isclass)
           if obj.__module__ == errors.__name__]


def test_every_warning_has_the_one_base_and_every_error_a_builtin_cause():
    assert [c for c in CLASSES if issubclass(c, Warning)], "no warning classes found"
    for cls in CLASSES:
        if issubclass(cls, Warning):
            assert issubclass(cls, errors.LiftedILCWarning), cls
        elif cls is not errors.LiftedILCError:
            assert issubclass(cls, errors.LiftedILCError), cls
            # Caught by code that knows nothing of liftedilc (python-control style).
            assert issubclass(cls, (ValueError, TypeError, ArithmeticError, OSError)), cls
        assert cls.__name__ in errors.__all__, cls
    # The top level re-exports the two bases (and a few common classes), python-control style.
    assert {"LiftedILCError", "LiftedILCWarning"} <= set(liftedilc.__all__)


def test_one_filter_silences_every_liftedilc_warning():
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", category=errors.LiftedILCWarning)
        for cls in CLASSES:
            if issubclass(cls, Warning):
                warnings.warn("x", cls, stacklevel=1)
        warnings.warn("other", UserWarning, stacklevel=1)
    assert [str(w.message) for w in seen] == ["other"]


def test_errors_are_raised_and_caught_as_builtins():
    with pytest.raises(ValueError):
        raise errors.DimensionError("shape (3,) expected (4,)")
