"""Deprecated location: the synthesis now lives in the modules of :mod:`liftedilc.synthesis`.

Kept only so that ``from liftedilc.synthesis.core import ...`` keeps working while the
callers move to ``from liftedilc.synthesis import ...``. ``fir_frequency_response`` is
:func:`liftedilc.operators.frequency.fir_frequency_response`.
"""

from liftedilc.operators.frequency import fir_frequency_response

from . import *  # noqa: F403
from . import __all__ as _all

__all__ = [*_all, "fir_frequency_response"]
