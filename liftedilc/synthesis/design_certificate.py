"""Certification of a synthesized learning filter at the user's trial length N.

The design's numbers are approximations (a frequency grid, a short lifted trial); the
certificate of each plant's trial map at the user's N, from
:func:`liftedilc.certification.certify`, is the number that counts
(``docs/theory/convergence.md``).
"""

from __future__ import annotations

from scipy.sparse.linalg import LinearOperator

from liftedilc._validate import as_int, check_choice
from liftedilc.certification import certify
from liftedilc.errors import ParameterError
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from .defaults import DENSE_CERTIFY_MAX_N, WINDOWS
from .fir import _exact_toeplitz, _trial_map
from .plants import (
    _check_same_dt,
    _design_plants,
    _markov,
    _optional_weight,
    _Plant,
    _prepare_plants,
)
from .results import DesignCertificate, LearningFilterDesign

#: Verdicts from worst to best: a design is as good as its worst plant.
_VERDICT_ORDER = ("divergent", "not monotonic", "asymptotic only", "inconclusive", "monotonic")


def _matrix_free_map(p: _Plant, taps, lead: int, N: int) -> LinearOperator:
    """``I - G L`` of the truncated window as a matrix-free operator (two convolutions)."""
    g = _markov(p, N + lead)
    G = CausalToeplitz(g[:N])
    Lt = Toeplitz(taps, lead, N)

    def mv(v):
        return v - G.matvec(Lt.matvec(v), method="convolution")

    def rmv(v):
        return v - Lt.rmatvec(G.rmatvec(v, method="convolution"))

    return LinearOperator((N, N), matvec=mv, rmatvec=rmv, matmat=mv, rmatmat=rmv,
                          dtype=float)


def _certify_operator(p: _Plant, taps, lead, N, window, weight, dense_max_n):
    """The trial map in the form :func:`certify` handles best (see :func:`certify_design`)."""
    if (weight is None and _exact_toeplitz(lead, window)) or N <= dense_max_n:
        return _trial_map(p, taps, lead, N, window, weight)
    if weight is not None:
        raise ParameterError(
            f"certify_design with a Q weight is dense-only: N={N} exceeds "
            f"dense_max_n={dense_max_n}")
    return _matrix_free_map(p, taps, lead, N)


def _certified_plants(design: LearningFilterDesign, plants, dt) -> list[_Plant]:
    if plants is None:
        return _design_plants(design.systems, design.shifts, design.dt)
    out = _prepare_plants(plants, dt if dt is not None else design.dt, "plants")
    _check_same_dt(out, design.dt, "plants", "the design")
    return out


def certify_design(design: LearningFilterDesign, N: int, *, plants=None,
                   dt: float | None = None, window: str | None = None,
                   dense_max_n: int = DENSE_CERTIFY_MAX_N, store_inputs: bool = True,
                   **certify_options) -> DesignCertificate:
    """Certify a synthesized learning filter's trial map at trial length ``N``.

    The map ``T_p = Q_N (I - G_p L)_N`` of every design plant (or of the given
    ``plants``) is certified by :func:`liftedilc.certification.certify`, which brackets
    ``||T_p||_2`` between a rigorous upper bound and a witness lower bound and gives the
    verdict. What it is handed:

    * pre-actuated window without ``Q`` (or a causal filter): the exact two-sided
      :class:`~liftedilc.operators.toeplitz.Toeplitz` section (frequency bound of its
      N-tap symbol, sinusoid witness, dense SVD for small N);
    * truncated window or a ``Q`` weight: the dense matrix for ``N <= dense_max_n``, else
      (truncated, no ``Q``) a matrix-free operator: then only a witness is available and a
      map that is in fact monotonic gets ``"inconclusive"``.

    Parameters
    ----------
    design : LearningFilterDesign
        The synthesized filter.
    N : int
        Trial length to certify.
    plants : system or sequence, optional
        Plants to certify instead of the design plants (e.g. a denser set).
    dt : float, optional
        Sample time for continuous ``plants`` (default: the design's).
    window : str, optional
        Override the design's window (e.g. to show what truncation does).
    dense_max_n : int
        Largest N handed over as a dense matrix when the map is not Toeplitz.
    store_inputs : bool
        Store the operators in the certificates (needed to re-check them stand-alone).
    **certify_options
        Passed on to :func:`liftedilc.certification.certify` (tolerances, ``dense=``, ...).

    Returns
    -------
    DesignCertificate
        The worst verdict over the plants, the bounds, one certificate per plant and the
        design's off-grid and plant-set checks; ``exact_toeplitz=False`` flags the
        truncated window.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.synthesis import certify_design, synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([1.0], [1, -0.5], 1.0), 2, grid=64)
    >>> cert = certify_design(d, 50)
    >>> cert.verdict, bool(cert.upper <= d.offgrid.worst * (1 + 1e-9))
    ('monotonic', True)
    """
    N = as_int(N, "N", minimum=1)
    window = design.window if window is None else check_choice(window, "window", WINDOWS)
    dense_max_n = as_int(dense_max_n, "dense_max_n", minimum=0)
    weight = _optional_weight(design.Q, design.dt)
    certs = []
    for i, p in enumerate(_certified_plants(design, plants, dt)):
        T = _certify_operator(p, design.taps, design.lead, N, window, weight, dense_max_n)
        label = (f"{design.method} learning filter ({design.lead} lead, "
                 f"{design.causal_taps} causal taps), plant {i}, N={N}, window={window}")
        certs.append(certify(T, store_inputs=store_inputs, label=label, **certify_options))
    return DesignCertificate(
        verdict=min((c.verdict for c in certs), key=_VERDICT_ORDER.index),
        upper=float(max(c.upper for c in certs)), lower=float(max(c.lower for c in certs)),
        per_plant=tuple(certs), N=N, window=window,
        exact_toeplitz=_exact_toeplitz(design.lead, window, weight),
        inaccurate_solution=design.solver.inaccurate, offgrid=design.offgrid,
        plant_check=design.plant_check)


__all__ = ["certify_design"]
