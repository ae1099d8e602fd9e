"""Convergence certificates: bounds, witnesses, verdicts, the certificate and its verification."""

from .certificate import *  # noqa: F403
from .certificate import __all__ as _cert_all
from .certify import *  # noqa: F403
from .certify import __all__ as _certify_all

__all__ = [*_certify_all, *_cert_all]
