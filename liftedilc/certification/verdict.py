"""Verdicts from proven enclosures, and :func:`certify`, the entry point.

Verdicts (:data:`~liftedilc.certification.tolerances.VERDICTS`): ``monotonic`` (upper bound
< 1), ``divergent`` (``rho >= 1`` proven), ``asymptotic only`` (``rho < 1`` proven and
witness lower bound > 1), ``not monotonic`` (witness lower bound > 1, ``rho`` not decided),
``inconclusive`` (the bounds straddle 1). A verdict is never given on an estimate alone,
and no certificate is issued whose own numbers contradict each other
(:func:`check_consistency`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import (
    CertificateError,
    DimensionError,
    InvalidChoiceError,
    NumericalError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.operators.blockstatespace import BLOCK_REALIZATION_RTOL
from liftedilc.operators.statespace import Realization, current_markov_policy

from . import _operator as ops
from .blocks import block_frequency_bound, block_norms, block_sup_bound, vector_sinusoid
from .bounds import FrequencyBound, finite_from_sup, frequency_bound, refine_peak, sup_bound
from .certificate import Certificate, library_versions, operator_record
from .conditioning import with_conditioning
from .exact_map import exact_map_record
from .norms import DenseNorm, LanczosNorm, norm_dense, norm_lanczos, peak_start_vector
from .radius import SpectralRadius, spectral_radius
from .sections import has_sections, section_bound
from .tolerances import (
    BLOCK_SVD_FACTOR,
    BORDERLINE_RTOL,
    DENSE_AUTO_MAX_N,
    DENSE_SVD_FACTOR,
    FFT_ROUNDING_FACTOR,
    GRID_RTOL,
    LANCZOS_AUTO_MAX_N,
    LANCZOS_MAXITER,
    LANCZOS_RTOL,
    MARKOV_ROUNDING_FACTOR,
    MATVEC_RTOL,
    MAX_GRID,
    POWER_ITERATIONS,
    REALIZATION_ATOL,
    TAIL_RTOL,
    TAIL_SAFETY,
    UNIT_ROUNDOFF,
)
from .witness import (
    Witness,
    block_sinusoid_witness,
    sinusoid,
    sinusoid_witness,
    vector_witness,
    witness_from_vector,
)

#: The values of ``certify(..., evidence=...)``.
EVIDENCE = ("decisive", "all")


def decide(rho_lower: float | None, rho_upper: float | None, lower: float,
           upper: float) -> tuple[str, str]:
    """Verdict from proven enclosures: returns ``(verdict, reason)``.

    The rules, in order: ``upper < 1`` is ``monotonic``; ``rho_lower >= 1`` is
    ``divergent``; ``lower > 1`` is ``asymptotic only`` when ``rho_upper < 1`` is proven,
    else ``not monotonic``; anything else is ``inconclusive``. Nothing is raised: a NaN
    compares False and ends in ``inconclusive``.

    Parameters
    ----------
    rho_lower, rho_upper : float or None
        Proven enclosure of the spectral radius of ``T`` (``None``: not computed).
    lower, upper : float
        Proven lower bound (a witness) and upper bound on ``||T||_2``.

    Returns
    -------
    verdict : str
        One of :data:`~liftedilc.certification.tolerances.VERDICTS`.
    reason : str
        The bound that proves it, with its value.

    Examples
    --------
    >>> from liftedilc.certification import decide
    >>> decide(0.2, 0.2, 0.3, 0.4)
    ('monotonic', 'upper bound 0.4 < 1')
    >>> decide(0.5, 0.5, 10.4, 10.6)[0]
    'asymptotic only'
    """
    if upper < 1.0:
        return "monotonic", f"upper bound {upper!r} < 1"
    if rho_lower is not None and rho_lower >= 1.0:
        return "divergent", f"spectral radius >= {rho_lower!r} >= 1"
    if lower > 1.0:
        if rho_upper is not None and rho_upper < 1.0:
            return "asymptotic only", (f"spectral radius <= {rho_upper!r} < 1 but witness "
                                       f"lower bound {lower!r} > 1")
        return "not monotonic", f"witness lower bound {lower!r} > 1"
    return "inconclusive", f"bounds [{lower!r}, {upper!r}] straddle 1"


def _ordered(lo, hi) -> bool:
    # NaN compares False: a NaN bound is a contradiction too.
    return lo is None or hi is None or bool(float(lo) <= float(hi))


def consistency_problems(cert: Certificate) -> list[str]:
    """What in ``cert`` contradicts its own numbers (empty when nothing does).

    Checked: ``lower <= upper`` for the norm and every witness, the spectral-radius
    enclosure ordered and below the norm's upper bound (``rho <= ||T||_2``), the frequency
    and N-independent bounds above the witness, and the verdict equal to :func:`decide` on
    the stored bounds.

    Parameters
    ----------
    cert : Certificate
        The certificate to check (issued by :func:`certify` or read from a file).

    Returns
    -------
    list of str
        One sentence per contradiction, naming the numbers; empty for a consistent
        certificate. Nothing is raised: this is what :func:`check_consistency` raises on.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify, consistency_problems
    >>> consistency_problems(certify(np.diag([0.5, 0.25])))
    []
    """
    norm, sr = cert.norm, cert.spectral_radius
    lower, upper = norm["lower"], norm["upper"]
    out = []
    if not _ordered(lower, upper) or math.isnan(float(upper)):
        out.append(f"norm lower bound {lower!r} > upper bound {upper!r}")
    for w in cert.witnesses:
        if not _ordered(w["lower"], upper):
            out.append(f"witness lower bound {w['lower']!r} > upper bound {upper!r}")
    if not _ordered(sr["lower"], sr["upper"]):
        out.append(f"spectral radius enclosure [{sr['lower']!r}, {sr['upper']!r}] reversed")
    if not _ordered(sr["lower"], upper):
        out.append(f"spectral radius >= {sr['lower']!r} above the norm bound {upper!r}")
    for name in ("frequency_bound", "sup_bound"):
        sec = getattr(cert, name)
        if sec is not None and not _ordered(lower, sec["upper"]):
            out.append(f"{name} {sec['upper']!r} below the witness lower bound {lower!r}")
    implied, _ = decide(sr["lower"], sr["upper"], lower, upper)
    if implied != cert.verdict:
        out.append(f"verdict {cert.verdict!r} is not the one its bounds imply ({implied!r})")
    return out


def check_consistency(cert: Certificate) -> Certificate:
    """Return ``cert``, or raise if its own numbers contradict each other.

    Parameters
    ----------
    cert : Certificate
        The certificate to check (:func:`consistency_problems` lists what is checked).

    Returns
    -------
    Certificate
        ``cert`` itself, unchanged.

    Raises
    ------
    CertificateError
        Naming each contradiction: a certificate like that is a bug in the bounds.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify, check_consistency
    >>> check_consistency(certify(np.diag([0.5, 0.25]))).verdict
    'monotonic'
    """
    problems = consistency_problems(cert)
    if problems:
        raise CertificateError(
            "refusing to issue a self-contradictory certificate (a bug in liftedilc, please "
            "report it with the operator): " + "; ".join(problems))
    return cert


# -----------------------------------------------------------------------------------------
# certify, step by step
# -----------------------------------------------------------------------------------------
@dataclass
class _Evidence:
    """What the steps of :func:`certify` have found so far."""

    op: object
    N: int
    evidence: str = "all"
    uppers: list = field(default_factory=list)        # (bound, method)
    witnesses: list = field(default_factory=list)     # Witness, in the order found
    notes: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    dense: DenseNorm | None = None
    lanczos: LanczosNorm | None = None
    freq: FrequencyBound | None = None
    supb: FrequencyBound | None = None
    exact: object = None                              # certify(..., exact_norm=...)

    def timed(self, name: str, fn):
        t = time.perf_counter()
        out = fn()
        self.timings[name] = time.perf_counter() - t
        return out


def _tolerances(dense, lanczos, sup, dense_factor, tail_rtol, grid_rtol, max_grid,
                lanczos_rtol, lanczos_maxiter, power_iterations) -> dict:
    """Validate the options; the tolerances recorded in the certificate."""
    for name, val in (("dense", dense), ("lanczos", lanczos), ("sup", sup)):
        if val not in (True, False, "auto"):
            raise InvalidChoiceError(f"{name} must be True, False or 'auto', got {val!r}")
    # A rounding allowance below 1 would turn the dense SVD into an estimate, not a bound.
    dense_factor = ops.factor_at_least_one(dense_factor, "dense_factor")
    for name, val in (("tail_rtol", tail_rtol), ("grid_rtol", grid_rtol),
                      ("lanczos_rtol", lanczos_rtol)):
        as_positive(val, name)
    return {"dense_factor": dense_factor, "tail_rtol": float(tail_rtol),
            "grid_rtol": float(grid_rtol),
            "max_grid": as_int(max_grid, "max_grid", minimum=16),
            "lanczos_rtol": float(lanczos_rtol),
            "lanczos_maxiter": as_int(lanczos_maxiter, "lanczos_maxiter", minimum=1),
            "power_iterations": as_int(power_iterations, "power_iterations", minimum=0),
            "fft_rounding_factor": FFT_ROUNDING_FACTOR, "tail_safety": TAIL_SAFETY,
            "markov_rounding_factor": MARKOV_ROUNDING_FACTOR, "matvec_rtol": MATVEC_RTOL}


#: What the certificate says of each dense engine: the upper bound's and the witness's
#: method.
_DENSE_METHODS = {
    "svd": ("dense SVD + rounding allowance", "top right singular vector (dense SVD)"),
    "gram": ("dense Gram eigenvalue + rounding allowance (T^T T formed: gamma_N ||T||_1 "
             "||T||_inf added)",
             "top right singular vector (dense Gram matrix, inverse iteration)")}


def _add_dense(ev: _Evidence, dense_factor: float) -> None:
    """The dense bound and its witness: under ``evidence="decisive"`` the Gram eigenvalue
    first (about half the SVD's time), the SVD only when that does not decide."""
    if ev.evidence == "decisive":
        _dense_by(ev, dense_factor, "gram")
        if _dense_decides(ev):
            return
        # Within its allowance of 1: the SVD's (another rounding term) may still decide. It
        # replaces the Gram bound and witness (one dense section, one dense witness).
        del ev.uppers[-1], ev.witnesses[-1]
        ev.notes.append("the dense Gram bound does not decide: the dense SVD was computed "
                        "instead")
    _dense_by(ev, dense_factor, "svd")


def _dense_by(ev: _Evidence, dense_factor: float, engine: str) -> None:
    t = time.perf_counter()
    # A composite map's rounding allowance (its filters' taps): once for bound and witness.
    structured = ops.structured_allowance(ev.op)
    ev.dense = norm_dense(ev.op, dense_factor=dense_factor, engine=engine,
                          structured=structured)
    upper_method, witness_method = _DENSE_METHODS[engine]
    ev.uppers.append((ev.dense.upper, upper_method))
    ev.witnesses.append(vector_witness(ev.op, ev.dense.vector, witness_method,
                                       {"kind": "singular_vector"}, structured))
    ev.timings[f"dense_{engine}"] = time.perf_counter() - t


def _dense_decides(ev: _Evidence) -> bool:
    """The dense bracket alone settles the norm question (``upper < 1`` or ``lower > 1``)."""
    return ev.dense.upper < 1.0 or ev.witnesses[-1].lower > 1.0


def _add_frequency_bounds(ev: _Evidence, sup, tol: dict, finite: bool = True) -> None:
    """The N-independent bound (from a stable realization) and, with ``finite``, the N-tap
    symbol bound."""
    kw = {"tail_rtol": tol["tail_rtol"], "grid_rtol": tol["grid_rtol"],
          "max_grid": tol["max_grid"]}
    column = ops.causal_column(ev.op)
    real = ev.op.realization if column is not None else None
    if real is not None and not isinstance(real, Realization):
        # A single-channel block operator carries a block realization: the block bound.
        _add_block_sup(ev, column[:, None, None], sup, kw)
        real = None
    elif sup is True and real is None and ops.block_column(ev.op) is None:
        raise SystemTypeError("sup=True needs a causal Toeplitz operator with a realization")
    if sup in (True, "auto") and real is not None:
        t = time.perf_counter()
        try:
            ev.supb = with_conditioning(_with_column_mismatch(ev, sup_bound(real, **kw), real),
                                        real, ev.notes)
        except (UnstableLoopError, NumericalError) as exc:
            if sup is True:
                raise
            ev.notes.append(f"no N-independent bound: {exc}")
        ev.timings["sup_bound"] = time.perf_counter() - t
    H = ops.block_column(ev.op)
    if H is not None:
        _add_block_sup(ev, H, sup, kw)
        if finite:
            ev.freq = ev.timed("frequency_bound", lambda: block_frequency_bound(H, **kw))
            ev.uppers.append((ev.freq.upper, "block frequency bound (N-tap matrix symbol)"))
    if finite and ops.scalar_toeplitz(ev.op):
        def freq():
            shared = finite_from_sup(ev.op, ev.supb) if ev.supb is not None else None
            return shared if shared is not None else frequency_bound(ev.op, **kw)

        ev.freq = ev.timed("frequency_bound", freq)
        ev.uppers.append((ev.freq.upper, "frequency bound (N-tap symbol)"))


def _add_block_sup(ev: _Evidence, H: np.ndarray, sup, kw: dict) -> None:
    """The N-independent bound of a block map from its realization (when stable)."""
    real = getattr(ev.op, "realization", None)
    if real is None or not hasattr(real, "markov"):
        if sup is True:
            raise SystemTypeError("sup=True needs a block causal Toeplitz operator with a "
                                  "realization")
        return
    if sup not in (True, "auto"):
        return
    t = time.perf_counter()
    try:
        supb = block_sup_bound(real, **kw)
        ev.supb = _with_block_mismatch(ev, H, supb, real)
    except (UnstableLoopError, NumericalError) as exc:
        if sup is True:
            raise
        ev.notes.append(f"no N-independent bound: {exc}")
    ev.timings["sup_bound"] = time.perf_counter() - t


def _with_block_mismatch(ev: _Evidence, H: np.ndarray, supb: FrequencyBound, real
                         ) -> FrequencyBound:
    """``supb`` valid for this operator too: plus ``sum_k ||H_k - C A^{k-1} B||_F`` over
    its stored (block) column, ``||T_N(H)|| <= ||T_N(h)|| + sum_k ||H_k - h_k||_2``.

    The realization is checked against the column only on its first samples when the
    operator is built; a column that departs from ``h`` by more than the construction
    tolerance (relative, plus the absolute floor ``REALIZATION_ATOL``) anywhere is not
    described by the realization: the claim is withdrawn (NumericalError). One check for
    every channel count (a SISO column is the ``1 x 1`` case).
    """
    with np.errstate(all="ignore"):
        diff = H - np.asarray(real.markov(H.shape[0]), dtype=float).reshape(H.shape)
        per = block_norms(diff) if np.all(np.isfinite(diff)) else np.full(1, np.inf)
    mismatch = float(np.sum(per)) * (1 + 2 * (H.shape[0] + 1) * UNIT_ROUNDOFF)
    if not math.isfinite(mismatch):
        raise NumericalError("the realization's impulse response overflows over the trial")
    if mismatch == 0.0:
        return supb
    scale = float(np.max(np.abs(H)))
    worst = float(np.max(np.abs(diff)))
    siso = H.shape[1:] == (1, 1)
    if worst > BLOCK_REALIZATION_RTOL * scale + REALIZATION_ATOL:
        at = int(np.argmax(np.max(np.abs(diff).reshape(H.shape[0], -1), axis=1)))
        raise NumericalError(
            f"the realization does not describe this operator's {'' if siso else 'block '}"
            f"column: they differ by {worst:.3e} ({worst / scale:.3e} relative) at sample "
            f"{at}, beyond the construction tolerance {BLOCK_REALIZATION_RTOL:g} relative + "
            f"{REALIZATION_ATOL:g}")
    if mismatch > BORDERLINE_RTOL * supb.upper:
        ev.notes.append(
            f"the {'' if siso else 'block '}column differs from the realization's impulse "
            f"response by {mismatch:.3e} (sum of {'|.|' if siso else 'Frobenius norms'}): "
            "added to the N-independent bound")
    return dataclasses.replace(
        supb, upper=supb.upper + mismatch, tail=supb.tail + mismatch,
        method=supb.method + "; column/realization mismatch added")


def _with_column_mismatch(ev: _Evidence, supb: FrequencyBound, real) -> FrequencyBound:
    """The ``1 x 1`` case of :func:`_with_block_mismatch` for a causal SISO operator."""
    column = ops.causal_column(ev.op)
    return _with_block_mismatch(ev, column[:, None, None], supb, real)


def _add_witnesses(ev: _Evidence, use_lanczos: bool, witness: bool, tol: dict) -> None:
    """The sinusoid witness (Toeplitz operators) and the Lanczos Ritz vector."""
    H = ops.block_column(ev.op)
    block_start = None
    if H is not None and ev.freq is not None:
        bw = ev.timed("sinusoid_witness", lambda: block_sinusoid_witness(
            H, ev.freq.omega_peak, tail_rtol=tol["tail_rtol"],
            power_iterations=tol["power_iterations"]))
        if witness:
            ev.witnesses.append(bw)
        g = bw.generator
        block_start = vector_sinusoid(H.shape[0], g["omega"], np.asarray(g["direction_real"])
                                      + 1j * np.asarray(g["direction_imag"]), g["phase"])
    elif witness and ev.freq is not None:
        ev.witnesses.append(ev.timed("sinusoid_witness", lambda: sinusoid_witness(
            ev.op, _peak_frequency(ev), power_iterations=tol["power_iterations"],
            tail_rtol=tol["tail_rtol"])))
    if not use_lanczos:
        return
    t = time.perf_counter()
    if not ops.scalar_toeplitz(ev.op) and not _has_adjoint(ev.op):
        # Lanczos on T^T T needs the adjoint; ||T v|| / ||v|| for any v does not.
        ev.notes.append("no adjoint (rmatvec): witness from power iterations of T, not "
                        "Lanczos on T^T T")
        ev.witnesses.append(_power_witness(ev.op, tol["lanczos_maxiter"]))
        ev.timings["power_witness"] = time.perf_counter() - t
        return
    if block_start is not None:
        v0 = block_start
    else:
        v0 = None if ev.freq is None else peak_start_vector(ev.op, ev.freq.omega_peak)
    ev.lanczos = norm_lanczos(ev.op, v0=v0, rtol=tol["lanczos_rtol"],
                              maxiter=tol["lanczos_maxiter"])
    ev.witnesses.append(witness_from_vector(
        ev.op, ev.lanczos.vector, method=f"Lanczos Ritz vector ({ev.lanczos.iterations} steps)",
        generator={"kind": "lanczos"}))
    ev.timings["lanczos"] = time.perf_counter() - t


#: Largest number of taps for which the witness frequency is refined (40 direct
#: evaluations of the symbol, O(taps) each).
REFINE_PEAK_MAX_TAPS = 2**17


def _peak_frequency(ev: _Evidence) -> float:
    """The grid peak of the frequency bound, refined by a golden-section search."""
    omega = ev.freq.omega_peak
    taps = _symbol_taps(ev.op, ev.freq.n_taps)
    if taps.shape[0] < 2 or taps.shape[0] > REFINE_PEAK_MAX_TAPS:
        return omega
    return refine_peak(taps, omega, 2 * math.pi / ev.freq.grid_size)


def _symbol_taps(op, n_taps: int):
    column = ops.causal_column(op)
    if column is not None:
        return column[:n_taps]
    taps, _ = ops.band(op)
    return taps


def _withdraw_refuted_sup(ev: _Evidence, lower: float) -> None:
    # sup |T(e^jw)| of the realization bounds ||T_N|| only if the realization reproduces
    # the column (checked only to a relative tolerance on its first samples when the
    # operator was built); a witness above it proves that it does not.
    if ev.supb is not None and lower > ev.supb.upper:
        ev.notes.append(
            f"no N-independent bound: the realization's sup_w |T(e^jw)| <= "
            f"{ev.supb.upper!r} is below the witness lower bound {lower!r}, so the "
            "realization does not describe this operator's column")
        ev.supb = None


def _has_adjoint(op) -> bool:
    try:
        op.rmatvec(np.zeros(op.shape[0]))
    except SystemTypeError:
        return False
    return True


def _power_witness(op, maxiter: int, seed: int = 0) -> Witness:
    """The best ``||T v|| / ||v||`` over power iterations ``v <- T v`` (no adjoint needed)."""
    v = np.random.default_rng(seed).standard_normal(op.shape[0])
    best, best_ratio = v, -1.0
    for _ in range(min(maxiter, 100)):
        y = ops.matvec(op, v)
        ratio = ops.norm2(y) / ops.norm2(v)
        if ratio > best_ratio:
            best, best_ratio = v, ratio
        if not np.any(y):
            break
        v = y / ops.norm2(y)
    return witness_from_vector(op, best, method="power iterations of T (no adjoint)",
                               generator={"kind": "power_iteration"})


def _radius(ev: _Evidence, lower: float, upper: float, dense_factor: float) -> SpectralRadius:
    if upper < 1.0 and ops.causal_column(ev.op) is None and ops.block_column(ev.op) is None:
        # rho <= ||T||_2 < 1 is already proven; a dense eigenvalue problem (O(N^3), with
        # eigenvectors for the Bauer-Fike radius) would add nothing to the verdict.
        return SpectralRadius(float("nan"), None, upper,
                              "not computed: rho <= ||T||_2 <= upper bound < 1", False)
    # Above the eigensolver's size limit the norm bounds are what is proven about rho.
    return spectral_radius(ev.op, dense_factor=dense_factor, norm_bounds=(lower, upper))


def _norm_section(ev: _Evidence, upper: float, upper_method: str, lower: float,
                  lower_method: str, store: bool) -> dict:
    dense = None if ev.dense is None else {
        "value": ev.dense.value, "upper": ev.dense.upper, "tolerance": ev.dense.tolerance,
        "singular_values": ev.dense.singular_values}
    if dense is not None and ev.evidence != "all":
        # (Not in certificates of evidence="all": they keep the fields of before.)
        dense["engine"] = ev.dense.engine
    out = {"upper": upper, "upper_method": upper_method, "lower": lower,
           "lower_method": lower_method, "dense": dense,
           "lanczos": None if ev.lanczos is None else {
               "value": ev.lanczos.value, "iterations": ev.lanczos.iterations}}
    if ev.exact is not None:
        # Only with exact_norm=: certificates without the field are of the matrix alone.
        out["exact_map"] = exact_map_record(ev.exact, store=store)
    return out


def _with_exact_map(ev: _Evidence, upper: float, upper_method: str, lower: float,
                    lower_method: str) -> tuple[float, str, float, str]:
    """The bracket widened to hold the exact map's proven norm enclosure too.

    ``[lower, upper]`` bounds the norm of the formed matrix; the exact map it was formed
    for (``exact_norm=``) differs from it by the construction error, which is in no
    allowance of the matrix's bounds: the hull of the two brackets holds both norms.
    """
    ex = ev.exact
    what = f"exact-map enclosure: {ex.method}"
    if ex.upper > upper:
        upper, upper_method = float(ex.upper), what
    if ex.lower < lower:
        lower, lower_method = float(ex.lower), what
    ev.notes.append(
        f"the bracket holds ||T||_2 of the formed matrix and of the exact map it was formed "
        f"for, proven in [{ex.lower!r}, {ex.upper!r}] (norm.exact_map): the matrix's "
        "construction error is in no allowance of its own bounds")
    return upper, upper_method, lower, lower_method


def _radius_with_exact_map(rho: SpectralRadius, ex) -> SpectralRadius:
    """``rho``'s enclosure widened to the exact map's: it is symmetric, so its ``rho`` is
    its norm, in ``[ex.lower, ex.upper]``."""
    lo = None if rho.lower is None else min(float(rho.lower), float(ex.lower))
    hi = None if rho.upper is None else max(float(rho.upper), float(ex.upper))
    if (lo, hi) == (rho.lower, rho.upper):
        return rho
    return SpectralRadius(rho.value, lo, hi, rho.method + "; enclosure widened to the exact "
                          "map's (symmetric: rho = ||T||_2, norm.exact_map)", rho.exact)


def _closing_notes(ev: _Evidence, verdict: str, lower: float, upper: float) -> None:
    # (Not when there is no upper bound: inf - lower <= inf would claim a borderline norm.)
    if verdict == "inconclusive" and math.isfinite(upper) \
            and upper - lower <= BORDERLINE_RTOL * max(upper, 1.0):
        ev.notes.append(
            f"||T||_2 is 1 to within the rounding allowances [{lower!r}, {upper!r}]: "
            "monotonic convergence can be neither proven nor refuted in floating point "
            "(e.g. T = beta (G G^T + beta I)^-1 when sigma_min(G)^2 is below eps * beta; "
            "such a T is non-expansive by construction, not by this certificate)")


def certify(T, *, dense: bool | str = "auto", lanczos: bool | str = "auto",
            witness: bool = True, sup: bool | str = "auto",
            dense_factor: float = DENSE_SVD_FACTOR, tail_rtol: float = TAIL_RTOL,
            grid_rtol: float = GRID_RTOL, max_grid: int = MAX_GRID,
            lanczos_rtol: float = LANCZOS_RTOL, lanczos_maxiter: int = LANCZOS_MAXITER,
            power_iterations: int = POWER_ITERATIONS, store_inputs: bool = True,
            label: str = "", notes: Sequence[str] = (),
            evidence: str = "decisive", exact_norm=None) -> Certificate:
    """Certify (or refute) monotonic convergence of ``e_k = T e_{k-1}``.

    Parameters
    ----------
    T : LiftedOperator, ndarray or LinearOperator
        The trial map on one trial of N samples (anything
        :func:`~liftedilc.operators.as_operator` accepts).
    dense : bool or "auto"
        Dense bound (the reference, with its rounding allowance, about ``dense_factor N
        eps s_1``: :func:`~liftedilc.certification.norm_dense`) and its top singular vector
        as a witness; ``"auto"``: for dense arrays, and for other operators with ``N <=
        DENSE_AUTO_MAX_N``.
    lanczos : bool or "auto"
        Lanczos Ritz vector (of ``J T`` for Toeplitz operators, of ``T^T T`` otherwise) as a
        witness (``"auto"``: ``N <= LANCZOS_AUTO_MAX_N`` when no dense bound is computed).
    witness : bool
        Windowed-sinusoid witness (Toeplitz operators; at the peak of the N-tap frequency
        bound, so not when ``evidence="decisive"`` skips that bound).
    sup : bool or "auto"
        N-independent bound from the operator's ``realization`` when it exists and is
        stable (lower-triangular Toeplitz operators, single-channel or block); ``"auto"``
        under ``evidence="decisive"``: only when no dense bound decides.
    dense_factor, tail_rtol, grid_rtol, max_grid, lanczos_rtol, lanczos_maxiter,
    power_iterations :
        Named tolerances (module constants give the defaults); recorded in the certificate.
    store_inputs : bool
        Store the operator data in the certificate (required to re-check it stand-alone).
    label : str
        Free text stored with the certificate.
    notes : sequence of str
        Extra notes from the caller (e.g. a report stage), stored after the certifier's
        own; a certificate is immutable once issued.
    evidence : {"decisive", "all"}
        ``"decisive"``: the dense bound is the top eigenvalue of the Gram matrix ``T^T T``
        (about half the time of the SVD; the SVD too when that does not decide), and once
        the dense bracket decides (upper bound below 1 or witness above 1) nothing else
        is computed: no N-tap frequency bound, no sinusoid witness, and the N-independent
        bound only with ``sup=True`` (a note says so). ``"all"``: the dense SVD and every
        bound the other options allow (what certificates before this option hold: their
        ``options`` have no ``evidence`` field). The verdict is the same either way; above
        the dense limit the two are the same.
    exact_norm : NormEnclosure, optional
        When ``T`` is a formed (rounded) matrix of an exact map whose norm has a proven
        enclosure (:func:`liftedilc.laws.norm_optimal.norm_enclosure`, what
        :func:`~liftedilc.certification.norm_optimal.certify_norm_optimal`
        passes): the bracket and the spectral-radius enclosure are widened to contain it
        (the map is symmetric: ``rho = ||T||_2``), so they hold the norm of the matrix and
        of the exact map; stored as ``norm.exact_map`` (its absence: the matrix alone,
        as before the option).

    Returns
    -------
    Certificate
        ``.verdict``, ``.upper``, ``.lower``, ``.rho``; ``.to_json()``, ``.save(path)``.

    Raises
    ------
    InvalidChoiceError
        For an option that is not True, False or "auto", or an ``evidence`` that is not
        "decisive" or "all".
    ParameterError
        For a tolerance out of range.
    SystemTypeError
        For ``sup=True`` on an operator without a realization, or ``notes`` that are not a
        sequence of strings.
    DimensionError
        For an ``exact_norm`` of a map with another number of rows than ``T``.
    CertificateError
        If the computed bounds contradict each other (a bug; never issued).

    Notes
    -----
    The rigorous upper bound is the smallest of those computed (dense bound plus allowance;
    the N-tap symbol bound for Toeplitz operators), the lower bound the largest witness.
    For a causal Toeplitz map the spectral radius ``|t0|`` is exact but nearly useless:
    ``t0 = 1 - h1 l0`` with ``h1 ~ Ts^3`` for the relative-degree-3 AMB, so ``rho`` is
    ``1 - 3e-13`` while ``||T||_2`` decides what the error does for thousands of trials.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification import certify
    >>> from liftedilc.operators import CausalToeplitz
    >>> cert = certify(CausalToeplitz([0.5, 10.0] + [0.0] * 8))   # the teaching case
    >>> cert.verdict, cert.rho
    ('asymptotic only', 0.5)
    >>> bool(cert.lower > 10)
    True
    >>> certify(CausalToeplitz(0.5 * 0.5 ** np.arange(30))).verdict
    'monotonic'
    """
    t_start = time.perf_counter()
    op = ops.square_operator(T)
    tol = _tolerances(dense, lanczos, sup, dense_factor, tail_rtol, grid_rtol, max_grid,
                      lanczos_rtol, lanczos_maxiter, power_iterations)
    if tuple(op.blocks) != (1, 1):
        # Recorded for block maps only: a single-channel certificate keeps the fields of
        # schema 1 (old certificates verify unchanged).
        tol["block_svd_factor"] = BLOCK_SVD_FACTOR
    route = ops.recorded_composite_route(op)
    if route is not None:
        # Recorded only where it applies (a composite map's dense matrix and matvec
        # allowance): certificates without it were computed by the "taps" route and verify
        # by it.
        tol["composite_route"] = route
    if current_markov_policy() == "checked":
        # The Markov parameters' route (operators.statespace.markov_route): certificates
        # without the field were computed by the block recursion alone and verify by it.
        tol["markov_policy"] = "checked"
    if evidence not in EVIDENCE:
        raise InvalidChoiceError(f"evidence must be one of {EVIDENCE}, got {evidence!r}")
    extra = _caller_notes(notes)
    if exact_norm is not None and int(exact_norm.dimension) != op.shape[0]:
        raise DimensionError(f"exact_norm bounds a {exact_norm.dimension}-row map, T has "
                             f"{op.shape[0]} rows")
    ev = _gather(_Evidence(op, op.shape[0], evidence, exact=exact_norm), dense, lanczos,
                 witness, sup, tol)
    options = {"dense": dense, "lanczos": lanczos, "witness": witness, "sup": sup,
               # Absent means "all" (certificates before the option): they verify unchanged.
               **({} if evidence == "all" else {"evidence": evidence})}
    return check_consistency(_conclude(ev, tol, options, t_start, store_inputs, str(label),
                                       extra))


def _gather(ev: _Evidence, dense, lanczos, witness, sup, tol: dict) -> _Evidence:
    """Every bound and witness the options ask for."""
    op, N = ev.op, ev.N
    use_dense = dense is True or (dense == "auto" and (ops.held_matrix(op) is not None
                                                       or N <= DENSE_AUTO_MAX_N))
    if use_dense:
        _add_dense(ev, tol["dense_factor"])
    if ev.evidence == "decisive" and ev.dense is not None and _dense_decides(ev):
        _decided_by_dense(ev, sup, tol)
    else:
        _add_frequency_bounds(ev, sup, tol)
    # With a dense SVD (sharper, and cheap at that size) the structured bound adds nothing.
    decided = not use_dense and has_sections(op) and _add_section_bound(ev, tol, witness)
    # A structured bound below 1 decides the verdict: an auto Lanczos would only refine
    # the witness.
    use_lanczos = lanczos is True or (lanczos == "auto" and not use_dense
                                      and N <= LANCZOS_AUTO_MAX_N and not decided)
    if use_lanczos and N < 2:
        # A Krylov space of a 1 x 1 operator is the operator itself: the dense SVD decides.
        use_lanczos = False
        if ev.dense is None:
            _add_dense(ev, tol["dense_factor"])
    _add_witnesses(ev, use_lanczos, witness, tol)
    return ev


def _decided_by_dense(ev: _Evidence, sup, tol: dict) -> None:
    """The dense bracket decides: only an asked-for N-independent bound is added."""
    if sup is True:
        _add_frequency_bounds(ev, sup, tol, finite=False)
    if ops.scalar_toeplitz(ev.op) or ops.block_column(ev.op) is not None:
        skipped = ("the N-tap frequency bound and the sinusoid witness" if sup is True else
                   "the N-tap frequency bound, the sinusoid witness and the N-independent "
                   "bound (sup=True computes it)")
        ev.notes.append(f"the dense bound decides at this N: {skipped} were not computed "
                        "(evidence='all' computes every bound)")


def _add_section_bound(ev: _Evidence, tol: dict, witness: bool) -> bool:
    """The structured bound of a product of Toeplitz sections (no dense SVD), and a
    windowed sinusoid at the symbol's peak as a witness; True when the bound is below 1."""
    t = time.perf_counter()
    try:
        sb = section_bound(ev.op, tail_rtol=tol["tail_rtol"], grid_rtol=tol["grid_rtol"],
                           max_grid=tol["max_grid"])
    except NumericalError as exc:
        ev.notes.append(f"no structured bound: {exc}")
        return False
    finally:
        ev.timings["section_bound"] = time.perf_counter() - t
    ev.uppers.append((sb.upper, "structured bound: " + sb.method))
    if sb.upper >= 1.0:
        ev.notes.append(
            f"the structured bound {sb.upper:.6g} (symbol {sb.symbol:.6g} + edge terms "
            f"{sb.edge:.6g}) does not decide: the dense SVD (dense=True; about 30 s at "
            f"N = 4000) does, or a design whose symbol sup plus edge terms is below 1")
    if witness:
        ev.witnesses.append(witness_from_vector(
            ev.op, sinusoid(ev.N, sb.omega_peak), method="windowed sinusoid at the symbol peak",
            generator={"kind": "section_sinusoid", "omega": sb.omega_peak}))
    return sb.upper < 1.0


def _conclude(ev: _Evidence, tol: dict, options: dict, t_start: float, store_inputs: bool,
              label: str, extra: tuple) -> Certificate:
    """The best bounds, the spectral radius, the verdict: the certificate."""
    if ev.uppers:
        upper, upper_method = min(ev.uppers, key=lambda p: p[0])
    else:
        upper, upper_method = math.inf, "none (no rigorous upper bound for this operator)"
        ev.notes.append("no rigorous upper bound: pass dense=True (or a Toeplitz operator)")
    best = max(ev.witnesses, key=lambda w: w.lower) if ev.witnesses else None
    lower = best.lower if best is not None else 0.0
    lower_method = best.method if best else "none"
    _withdraw_refuted_sup(ev, lower)
    if ev.exact is not None:
        upper, upper_method, lower, lower_method = _with_exact_map(
            ev, upper, upper_method, lower, lower_method)
    rho = ev.timed("spectral_radius", lambda: _radius(ev, lower, upper, tol["dense_factor"]))
    if ev.exact is not None:
        rho = _radius_with_exact_map(rho, ev.exact)
    verdict, reason = decide(rho.lower, rho.upper, lower, upper)
    _closing_notes(ev, verdict, lower, upper)
    ev.timings["total"] = time.perf_counter() - t_start
    if ops.causal_column(ev.op) is not None:
        ev.notes.append(
            "rho = |t0| is exact for a causal Toeplitz map but says little: for T = I - G L, "
            "t0 = 1 - h1 l0 with h1 ~ Ts^r for relative degree r")
    if ops.block_column(ev.op) is not None:
        ev.notes.append(
            "rho = rho(H_0) of the leading block is exact for a block causal Toeplitz map but "
            "says little: for T = I - G L, H_0 = I - G_0 L_0 with G_0 ~ Ts^r")
    return Certificate(
        verdict=verdict, reason=reason, N=int(ev.op.N), kind=ev.op.kind,
        blocks=tuple(int(b) for b in ev.op.blocks),
        operator=operator_record(ev.op, store=store_inputs), spectral_radius=rho.to_dict(),
        norm=_norm_section(ev, upper, upper_method, lower, lower_method, store_inputs),
        frequency_bound=None if ev.freq is None else ev.freq.to_dict(),
        sup_bound=None if ev.supb is None else ev.supb.to_dict(),
        witness=None if best is None else best.to_dict(),
        witnesses=[w.to_dict(include_vector=False) for w in ev.witnesses],
        tolerances=tol, versions=library_versions(), timings=ev.timings,
        notes=(*ev.notes, *extra), label=label, options=options)


def _caller_notes(notes) -> tuple[str, ...]:
    # A single string would be split into characters: refuse it.
    if isinstance(notes, str) or not all(isinstance(n, str) for n in notes):
        raise SystemTypeError(f"notes must be a sequence of strings, got {notes!r}")
    return tuple(notes)


__all__ = ["decide", "certify", "consistency_problems", "check_consistency"]
