"""The bearing paper's test signals (Tang et al. 2019, Sec. 6).

The generic :func:`~liftedilc.simulate.step_reference` and
:func:`~liftedilc.simulate.harmonic_reference` take every number from the caller; these are
the paper's choices:

* the step reference of 0.5 mm (:data:`PAPER_REFERENCE_AMPLITUDE`): **64 % of the 0.78 mm
  air gap**, far outside the linear range (the nonlinear model shows it);
* the harmonic reference ``r = 0.5e-3 (1 - exp(-1200 t)) sin(3000 t)``;
* the trial-varying disturbance :class:`PaperDisturbance`,
  ``d_k(t) = A (0.01 k + 0.001 k exp(-2t - 1.4k) sin(2t - k))`` N with amplitude ``A``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liftedilc.errors import NonFiniteError
from liftedilc.simulate import harmonic_reference, step_reference

#: The paper's reference amplitude (m): 0.5 mm, 64 % of the 0.78 mm air gap.
PAPER_REFERENCE_AMPLITUDE = 0.5e-3

#: Angular frequency (rad/s) of the paper's harmonic reference.
PAPER_HARMONIC_OMEGA = 3000.0

#: Rate (1/s) of the paper's harmonic reference's ramp-in ``1 - exp(-rate t)``.
PAPER_HARMONIC_RATE = 1200.0


def paper_step_reference(N: int, *, dt: float,
                         amplitude: float = PAPER_REFERENCE_AMPLITUDE) -> np.ndarray:
    """The paper's step reference (0.5 mm unless ``amplitude`` is given) at ``0..N``.

    Parameters
    ----------
    N : int
        Trial length (the reference has ``N + 1`` samples, ``t = 0 .. N dt``).
    dt : float
        Sample time (s).
    amplitude : float, optional
        Step height (m).

    Returns
    -------
    ndarray, shape (N + 1,)

    Examples
    --------
    >>> from liftedilc.apps.amb import paper_step_reference
    >>> float(paper_step_reference(4, dt=1e-5)[0])
    0.0005
    """
    return step_reference(N, dt=dt, amplitude=amplitude)


def paper_harmonic_reference(N: int, *, dt: float,
                             amplitude: float = PAPER_REFERENCE_AMPLITUDE) -> np.ndarray:
    """The paper's ``amplitude (1 - exp(-1200 t)) sin(3000 t)`` sampled at ``0..N``.

    Parameters
    ----------
    N : int
        Trial length (``N + 1`` samples).
    dt : float
        Sample time (s).
    amplitude : float, optional
        Amplitude (m); the paper's 0.5 mm by default.

    Returns
    -------
    ndarray, shape (N + 1,)

    Examples
    --------
    >>> from liftedilc.apps.amb import paper_harmonic_reference
    >>> paper_harmonic_reference(1000, dt=1e-5).shape
    (1001,)
    """
    return harmonic_reference(N, dt=dt, amplitude=amplitude, omega=PAPER_HARMONIC_OMEGA,
                              rate=PAPER_HARMONIC_RATE)


@dataclass(frozen=True)
class PaperDisturbance:
    """``d_k(t) = amplitude (0.01 k + 0.001 k exp(-2t - 1.4k) sin(2t - k))`` [N].

    Call it as ``d(k, t)``: trial ``k``, times ``t`` in s; the result is in N times
    ``amplitude``.

    Parameters
    ----------
    amplitude : float
        Scale ``A`` of the disturbance (default 1: the paper's).

    Raises
    ------
    NonFiniteError
        If ``amplitude`` is not a finite number.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb import PaperDisturbance
    >>> round(float(PaperDisturbance()(3, np.zeros(1))[0]), 6)
    0.029994
    """

    amplitude: float = 1.0

    def __post_init__(self):
        if isinstance(self.amplitude, bool) or not isinstance(self.amplitude, (int, float)) \
                or not np.isfinite(self.amplitude):
            raise NonFiniteError(
                f"disturbance amplitude must be a finite number, got {self.amplitude!r}")

    def __call__(self, k: int, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self.amplitude * (0.01 * k + 0.001 * k * np.exp(-2 * t - 1.4 * k)
                                 * np.sin(2 * t - k))


__all__ = ["PAPER_REFERENCE_AMPLITUDE", "PAPER_HARMONIC_OMEGA", "PAPER_HARMONIC_RATE",
           "paper_step_reference", "paper_harmonic_reference", "PaperDisturbance"]
