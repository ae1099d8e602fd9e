"""Input validation shared by the public functions.

Each checker raises one error (from :mod:`liftedilc.errors`) whose message names the
argument and the offending value, and returns a clean numpy object otherwise.
"""

from __future__ import annotations

import numbers

import numpy as np

from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    NonFiniteError,
    ParameterError,
    SystemTypeError,
)


def _reject_complex(value: object, name: str) -> None:
    # numpy would drop the imaginary part with only a ComplexWarning: a wrong operator.
    if np.iscomplexobj(value):
        raise SystemTypeError(f"{name} must be real, got complex values (dtype "
                              f"{np.asarray(value).dtype})")


def _short(value: object, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_vector(value: object, name: str, *, length: int | None = None,
              allow_empty: bool = False) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, or raise naming ``name``."""
    _reject_complex(value, name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"{name} must be a real numeric array, got {_short(value)}") from exc
    if arr.ndim != 1:
        raise DimensionError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if not allow_empty and arr.size == 0:
        raise DimensionError(f"{name} must not be empty")
    if length is not None and arr.shape[0] != length:
        raise DimensionError(f"{name} must have length {length}, got {arr.shape[0]}")
    check_finite(arr, name)
    return arr


def as_signal(value: object, name: str, length: int) -> np.ndarray:
    """Return a trial signal (shape ``(N,)`` or ``(N, k)``) as a finite float array."""
    _reject_complex(value, name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"{name} must be a real numeric array, got {_short(value)}") from exc
    if arr.ndim not in (1, 2) or arr.shape[0] != length:
        raise DimensionError(
            f"{name} must have shape ({length},) or ({length}, k), got {arr.shape}")
    check_finite(arr, name)
    return arr


def as_matrix(value: object, name: str, *, square: bool = False) -> np.ndarray:
    _reject_complex(value, name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SystemTypeError(f"{name} must be a real numeric matrix, got {_short(value)}") from exc
    if arr.ndim != 2:
        raise DimensionError(f"{name} must be two-dimensional, got shape {arr.shape}")
    if square and arr.shape[0] != arr.shape[1]:
        raise DimensionError(f"{name} must be square, got shape {arr.shape}")
    check_finite(arr, name)
    return arr


def check_finite(arr: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(np.ravel(arr)))
        raise NonFiniteError(
            f"{name} contains non-finite values (first at flat index {bad[0]}: "
            f"{np.ravel(arr)[bad[0]]})")


def as_int(value: object, name: str, *, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise SystemTypeError(f"{name} must be an integer, got {_short(value)}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {value}")
    return value


def as_positive(value: object, name: str, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SystemTypeError(f"{name} must be a real number, got {_short(value)}")
    value = float(value)
    if not np.isfinite(value):
        raise NonFiniteError(f"{name} must be finite, got {value}")
    if value < 0 or (value == 0 and not allow_zero):
        raise ParameterError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value}")
    return value


def check_choice(value: object, name: str, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InvalidChoiceError(
            f"{name} must be one of {', '.join(repr(c) for c in choices)}; got {_short(value)}")
    return value
