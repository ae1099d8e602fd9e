"""Shared test helpers: comparing a run's printed text with the text the docs recorded."""

from __future__ import annotations

import re

import pytest

#: Relative tolerance on numbers when recorded output (a docs page, docs/outputs/*.txt) is
#: compared with a new run: solver iterates (Clarabel) and BLAS move the last printed digit;
#: a material change (a different verdict, a factor in a norm) still fails.
NUMBER_RTOL = 2e-2
#: Below this magnitude a printed number is a rounding residue (a relative error, the
#: difference of two computations of the same thing); such numbers change by small factors
#: between BLAS builds, so they are compared only to within ``ROUNDING_FACTOR``.
ROUNDING_LEVEL = 1e-10
ROUNDING_FACTOR = 10.0

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
# Wall-clock times ("(10.2 s)", "57 ms") are not results: masked before comparing.
_TIME = re.compile(r"(?<![\w.])(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*(?:ms|s)\b")


def _close(x: float, y: float) -> bool:
    if abs(x) <= ROUNDING_LEVEL and abs(y) <= ROUNDING_LEVEL:
        lo, hi = sorted((abs(x), abs(y)))
        return hi == 0 or (lo > 0 and hi / lo <= ROUNDING_FACTOR)
    return abs(x - y) <= NUMBER_RTOL * max(abs(x), abs(y))


def same_output(got: str, expected: str, *, mask_times: bool = False) -> bool:
    """True when two printed texts are equal but for the last digits of their numbers."""
    if mask_times:
        got, expected = _TIME.sub("<time>", got), _TIME.sub("<time>", expected)
    if _NUMBER.sub("#", got) != _NUMBER.sub("#", expected):
        return False
    return all(_close(float(a), float(b))
               for a, b in zip(_NUMBER.findall(got), _NUMBER.findall(expected), strict=True))


@pytest.fixture
def compare_output():
    """The :func:`same_output` comparison, for tests of recorded docs output."""
    return same_output
