"""Learning laws: one module per family behind the :class:`LearningLaw` protocol."""

from .base import LawMaps, LearningLaw
from .core import *  # noqa: F403
from .core import __all__ as _core_all

__all__ = ["LawMaps", "LearningLaw", *_core_all]
