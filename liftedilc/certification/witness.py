"""Witnesses: rigorous lower bounds ``||T||_2 >= ||T v|| / ||v|| - allowance``.

A witness is a vector ``v``: the dense top singular vector (small ``N``), a Lanczos Ritz
vector (moderate ``N``), or, for long trials, a sine-windowed sinusoid at the peak
frequency ``v_t = sin(pi (t+1)/(N+1)) cos(w t + phi)`` (optionally refined by power
iterations). Lanczos slows down as ``N`` grows (the top singular values cluster), so large
``N`` is certified by the bracket (rigorous upper bound, witness lower bound), not by
iterating to convergence. The lower bound is the recomputed ``||T v|| / ||v||`` minus a
rounding allowance; for causal Toeplitz operators the matvec uses the first ``n`` taps and
subtracts ``sum_{k>=n} |c_k|`` (``||T_N - T_n||_2`` is at most that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import ParameterError, SystemTypeError

from . import _operator as ops
from .blocks import block_tail_sums, choose_block_taps, peak_direction, vector_sinusoid
from .bounds import _choose_taps, _tail_sums, frequency_bound
from .tolerances import (
    EPS,
    FFT_ROUNDING_FACTOR,
    MATVEC_RTOL,
    MAX_TAPS,
    POWER_ITERATIONS,
    TAIL_RTOL,
    UNIT_ROUNDOFF,
)


@dataclass(frozen=True)
class Witness:
    """A vector ``v`` with the rigorous lower bound ``||T|| >= ||T v|| / ||v|| - allowance``.

    ``generator`` rebuilds ``v`` (kind ``"sinusoid"``: frequency, phase, window, power
    iterations, taps; kinds ``"singular_vector"`` and ``"lanczos"``: the vector is stored).

    Built by :func:`witness_from_vector`, :func:`sinusoid_witness` and
    :func:`block_sinusoid_witness`.

    Parameters
    ----------
    lower : float
        The rigorous lower bound ``max(ratio - allowance, 0)``.
    ratio : float
        The computed ``||T v|| / ||v||``.
    allowance : float
        Rounding (and dropped-tail) allowance of ``ratio``.
    method : str
        How ``v`` was made.
    generator : dict
        What :func:`rebuild_witness` needs to rebuild it.
    vector : ndarray or None
        The unit vector, when it is not rebuilt from ``generator``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.witness import witness_from_vector
    >>> w = witness_from_vector(np.diag([3.0, 1.0]), [1.0, 0.0])
    >>> w.ratio, bool(0 < w.allowance < 1e-14), w.to_dict(include_vector=False)["method"]
    (3.0, True, 'given vector')
    """

    lower: float
    ratio: float
    allowance: float
    method: str
    generator: dict
    vector: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_dict(self, *, include_vector: bool = True) -> dict:
        out = {"lower": self.lower, "ratio": self.ratio, "allowance": self.allowance,
               "method": self.method, "generator": dict(self.generator)}
        if include_vector and self.vector is not None:
            out["vector"] = self.vector
        return out



def sinusoid(N: int, omega: float, phase: float = 0.0) -> np.ndarray:
    """Sine-windowed sinusoid ``sin(pi (t+1)/(N+1)) cos(omega t + phase)``, unit 2-norm.

    The sine window is the lowest Dirichlet mode of the trial: among windows vanishing at
    both ends it has the smallest spectral spread ``int w'^2 / int w^2 = (pi/N)^2``, so the
    Rayleigh quotient loses ``O((pi/N)^2)`` against ``sup |T|^2``.

    Parameters
    ----------
    N : int
        Length (samples).
    omega : float
        Frequency (rad/sample).
    phase : float
        Phase (rad) at ``t = 0``.

    Returns
    -------
    ndarray, shape (N,)
        The unit vector (the window alone if the product vanishes).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.witness import sinusoid
    >>> np.round(sinusoid(4, 0.0), 6)
    array([0.371748, 0.601501, 0.601501, 0.371748])
    """
    t = np.arange(N, dtype=float)
    v = np.sin(math.pi * (t + 1) / (N + 1)) * np.cos(omega * t + phase)
    nv = np.linalg.norm(v)
    if nv == 0.0:
        v = np.sin(math.pi * (t + 1) / (N + 1))
        nv = np.linalg.norm(v)
    return v / nv


class _TruncatedCausal:
    """``T_n`` (first ``n`` taps) applied by overlap-add FFT convolution, plus its tail norm."""

    def __init__(self, c: np.ndarray, n: int):
        self.N = c.shape[0]
        self.c = np.asarray(c[:n], dtype=float)
        self.tail = float(_tail_sums(c)[n])
        self.l1 = float(np.sum(np.abs(self.c)))
        self.l2 = ops.norm2(self.c)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        if x.ndim == 1:
            return sig.oaconvolve(self.c, x)[: self.N] if len(self.c) > 1 else self.c[0] * x
        return sig.oaconvolve(self.c[:, None], x, axes=0)[: self.N]

    def rmatvec(self, x: np.ndarray) -> np.ndarray:
        return self.matvec(x[::-1])[::-1]

    def allowance(self, ratio: float) -> float:
        # FFT convolution rounding (module notes) plus the dropped tail ||T_N - T_n||.
        return _conv_allowance(self.l1, self.l2, len(self.c), self.N) + self.tail


def _conv_allowance(l1: float, l2: float, n_taps: int, N: int) -> float:
    """Rounding allowance of ``||fl(c * v) - c * v||_2`` per unit ``||v||_2``.

    Covers both ways scipy convolves: direct sums (``|err| <= gamma_n |c| * |v|``, so
    ``||err||_2 <= n u ||c||_1 ||v||_2`` by Young's inequality, ``n`` the number of taps)
    and FFT convolution (Higham's FFT bound through the transforms of ``c`` and ``v``:
    ``~ log2(L) eps (||c||_1 + sqrt(N) ||c||_2) ||v||_2``, times ``FFT_ROUNDING_FACTOR``).
    """
    L = math.log2(2 * N + 2)
    fft = FFT_ROUNDING_FACTOR * L * EPS * (l1 + math.sqrt(N) * l2)
    direct = 1.01 * n_taps * UNIT_ROUNDOFF * l1
    return fft + direct


def _ratio_and_allowance(op, v: np.ndarray, structured: float | None = None
                         ) -> tuple[float, float]:
    """``||T v|| / ||v||`` and its rounding allowance (per unit ``||v||``); ``structured``:
    the operator's ``_operator.structured_allowance`` when the caller has it."""
    nv = ops.norm2(v)
    y = ops.matvec(op, v)
    ratio = ops.norm2(y) / nv
    N = v.shape[0]
    matrix = ops.held_matrix(op)
    H = ops.block_column(op)
    if ops.scalar_toeplitz(op):
        c, _ = ops.band(op)
        allow = _conv_allowance(float(np.sum(np.abs(c))), ops.norm2(c), len(c), N)
    elif H is not None:
        # ops.matvec ran the checked block convolution of the full block column.
        allow = block_conv_allowance(H, H.shape[0])
    elif matrix is not None:
        # |fl(Tv) - Tv| <= gamma_N |T||v|  =>  ||.||_2 <= gamma_N ||T||_F ||v||_2.
        gN = N * UNIT_ROUNDOFF / (1 - N * UNIT_ROUNDOFF)
        allow = gN * ops.norm2(matrix)
    else:
        # A composite map's rounding is relative to its intermediate scale, not to ||T v||.
        if structured is None:
            structured = ops.structured_allowance(op)
        allow = max(MATVEC_RTOL * ratio, structured)
    # Norm computations and the division: a few more roundings, relative.
    allow += 4 * N * UNIT_ROUNDOFF * ratio
    return ratio, allow


def witness_from_vector(T, v, *, method: str = "given vector",
                        generator: dict | None = None) -> Witness:
    """Rigorous lower bound ``||T|| >= ||T v|| / ||v|| - allowance`` for a given vector.

    Parameters
    ----------
    T : operator
        A square operator.
    v : array_like, shape (N,)
        The (nonzero) vector.
    method : str
        Label stored in the witness.
    generator : dict, optional
        Stored in the witness (default ``{"kind": "vector"}``).

    Returns
    -------
    Witness
        With the unit vector stored.

    Raises
    ------
    SystemTypeError, DimensionError
        If ``T`` is not a square operator, or ``v`` has the wrong length.
    ParameterError
        If ``v`` is zero.

    Examples
    --------
    The dense top singular vector is a witness within rounding of the norm:

    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import norm_dense
    >>> T = CausalToeplitz(0.8 ** np.arange(200))
    >>> d = norm_dense(T)
    >>> from liftedilc.certification.witness import witness_from_vector
    >>> w = witness_from_vector(T, d.vector)
    >>> bool(w.lower <= d.value <= d.upper), bool(d.value - w.lower < 1e-10)
    (True, True)
    """
    return vector_witness(ops.square_operator(T), v, method, generator)


def vector_witness(op, v, method: str, generator: dict | None,
                   structured: float | None = None) -> Witness:
    """:func:`witness_from_vector` of a checked square operator (``structured``: its
    ``_operator.structured_allowance``, when the caller has computed it)."""
    v = as_vector(v, "v", length=op.shape[0])
    if not np.any(v):
        raise ParameterError("witness vector v must not be zero")
    ratio, allow = _ratio_and_allowance(op, v, structured)
    gen = generator if generator is not None else {"kind": "vector"}
    return Witness(max(ratio - allow, 0.0), ratio, allow, method, gen, v / np.linalg.norm(v))


def sinusoid_witness(T, omega: float | None = None, *, power_iterations: int = POWER_ITERATIONS,
                     n_taps: int | None = None, tail_rtol: float = TAIL_RTOL) -> Witness:
    """Windowed-sinusoid witness at ``omega`` (default: the peak of :func:`frequency_bound`).

    For causal Toeplitz ``T`` the matvecs use the first ``n_taps`` taps by overlap-add FFT
    (O(N log n)) and the lower bound subtracts the dropped tail. Phases 0 and pi/2 are both
    tried (they differ near w = 0 and w = pi); then ``power_iterations`` steps ``v <- T^T T
    v`` raise the Rayleigh quotient. Deterministic: :func:`rebuild_witness` repeats it.

    Parameters
    ----------
    T : operator
        A square operator.
    omega : float, optional
        Frequency (rad/sample); required for operators without a frequency response.
    power_iterations : int
        Steps ``v <- T^T T v`` (default ``POWER_ITERATIONS``).
    n_taps : int, optional
        Taps used by the matvec of a causal Toeplitz operator (default: the tail rule).
    tail_rtol : float
        Relative tail of the taps that may be dropped (default ``TAIL_RTOL``).

    Returns
    -------
    Witness
        With the generator (no stored vector).

    Raises
    ------
    SystemTypeError
        If ``omega`` is missing for an operator that is not scalar Toeplitz.
    ParameterError
        If ``power_iterations < 0`` or ``n_taps < 1``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.certification import norm_dense
    >>> T = CausalToeplitz(0.8 ** np.arange(200))
    >>> from liftedilc.certification.witness import rebuild_witness, sinusoid_witness
    >>> w = sinusoid_witness(T)
    >>> bool(w.lower <= norm_dense(T).value), bool(w.lower > 0.999 * norm_dense(T).value)
    (True, True)
    >>> rebuild_witness(T, w.generator).lower == w.lower
    True
    """
    lin = ops.square_operator(T)
    N = lin.shape[0]
    power_iterations = as_int(power_iterations, "power_iterations", minimum=0)
    if omega is None:
        if not ops.scalar_toeplitz(lin):
            raise SystemTypeError("omega is required for operators without a frequency response")
        omega = frequency_bound(lin, tail_rtol=tail_rtol).omega_peak
    omega = float(omega)
    column = ops.causal_column(lin)
    if column is not None:
        if n_taps is None:
            n_taps, _ = _choose_taps(column, tail_rtol, MAX_TAPS)
        op = _TruncatedCausal(column, as_int(n_taps, "n_taps", minimum=1))
        mv, rmv = op.matvec, op.rmatvec
    else:
        op = None

        def mv(x):
            return ops.matvec(lin, x)

        def rmv(x):
            return ops.rmatvec(lin, x)
    V = np.column_stack([sinusoid(N, omega, 0.0), sinusoid(N, omega, math.pi / 2)])
    Y = mv(V)
    ratios = np.linalg.norm(Y, axis=0)
    j = int(np.argmax(ratios))
    phase = (0.0, math.pi / 2)[j]
    v = V[:, j]
    for _ in range(power_iterations):
        v = rmv(mv(v))
        v = v / np.linalg.norm(v)
    gen = {"kind": "sinusoid", "N": N, "omega": omega, "phase": phase, "window": "sine",
           "power_iterations": power_iterations,
           "n_taps": None if op is None else int(len(op.c))}
    if op is None:
        ratio, allow = _ratio_and_allowance(lin, v)
    else:
        y = op.matvec(v)
        ratio = ops.norm2(y) / ops.norm2(v)
        allow = op.allowance(ratio) + 4 * N * UNIT_ROUNDOFF * ratio
    return Witness(max(ratio - allow, 0.0), ratio, allow,
                   f"sine-windowed sinusoid at w = {omega:.9g} rad/sample, "
                   f"{power_iterations} power iterations", gen, None)


def block_conv_allowance(H: np.ndarray, N: int) -> float:
    """Per unit ``||x||_2``: a bound on ``||fl(T x) - T x||_2`` of the block convolution.

    The computation is :func:`~liftedilc.certification._operator.block_convolve_checked`:
    output channel ``i`` is one inverse FFT of ``sum_j F h_ij F x_j``. Each pair ``(i, j)``
    on its own is the SISO FFT convolution, within ``a_ij ||x_j||`` (the allowance of
    :func:`_conv_allowance` at the FFT length used); the inverse transform of the sum errs
    by at most the sum of the pairs' inverse-transform errors (it is linear, its error
    bound proportional to the norm of its input), and the ``m``-term sum per frequency adds
    ``1.01 m u ||h_ij||_1 ||x_j||`` (Parseval and Young). So ``||err_i|| <= sum_j alpha_ij
    ||x_j||`` and ``||err||_2 <= ||alpha||_2 ||x||_2 <= ||alpha||_F ||x||_2``.

    Parameters
    ----------
    H : ndarray, shape (n, p, m)
        The block column (``n`` blocks ``p x m``) that is convolved.
    N : int
        Trial length (samples) of the convolution.

    Returns
    -------
    float
        The allowance per unit ``||x||_2`` (dimensionless factor of ``||x||_2``).

    Examples
    --------
    >>> import numpy as np
    >>> H = np.zeros((50, 2, 2))
    >>> H[:, 0, 0] = 0.5 ** np.arange(50)
    >>> H[0, 1, 1], H[1, 0, 1] = 0.3, 0.1
    >>> from liftedilc.certification.witness import block_conv_allowance
    >>> bool(0 < block_conv_allowance(H, 50) < 1e-12)
    True
    """
    n, p, m = H.shape
    # _conv_allowance takes the FFT length as 2 N + 2: pass an N that covers the one used.
    Nc = max(N, (ops.block_fft_length(N, n) + 1) // 2)
    alpha = np.zeros((p, m))
    for i in range(p):
        for j in range(m):
            h = H[:, i, j]
            l1 = float(np.sum(np.abs(h))) * (1.0 + 2.0 * (n + 1) * UNIT_ROUNDOFF)
            alpha[i, j] = _conv_allowance(l1, ops.norm2(h), n, Nc) \
                + 1.01 * m * UNIT_ROUNDOFF * l1
    return ops.norm2(alpha) * (1 + 4 * p * m * UNIT_ROUNDOFF)


def block_sinusoid_witness(H: np.ndarray, omega: float, *, direction=None,
                           n_taps: int | None = None, tail_rtol: float = TAIL_RTOL,
                           power_iterations: int = POWER_ITERATIONS) -> Witness:
    """Witness ``||T_N|| >= ||T v|| / ||v|| - allowance`` from a windowed vector sinusoid.

    ``H`` is the ``(N, p, p)`` block column. The matvec uses the first ``n_taps`` blocks
    (default: the tail rule of the bound) and the allowance adds the dropped tail
    ``sum_{k>=n} ||H_k||_F``. Both phases 0 and pi/2 are tried, then ``power_iterations``
    steps ``v <- T^T T v`` (same truncated taps); deterministic from the stored ``(omega,
    direction, phase, n_taps, power_iterations)``.

    Parameters
    ----------
    H : ndarray, shape (N, p, p)
        Block column of the square block causal Toeplitz map.
    omega : float
        Frequency (rad/sample).
    direction : array_like of complex, shape (p,), optional
        Channel direction (default: the top right singular vector of the symbol at
        ``omega``).
    n_taps : int, optional
        Blocks used by the matvec (``1 <= n_taps <= N``).
    tail_rtol : float
        Relative tail that may be dropped when ``n_taps`` is chosen.
    power_iterations : int
        Steps ``v <- T^T T v``.

    Returns
    -------
    Witness
        With the generator (no stored vector).

    Raises
    ------
    ParameterError
        If ``n_taps`` is out of range, ``direction`` is not ``p`` finite numbers, or
        ``power_iterations < 0``.

    Examples
    --------
    >>> import numpy as np
    >>> H = np.zeros((50, 2, 2))
    >>> H[:, 0, 0] = 0.5 ** np.arange(50)
    >>> H[0, 1, 1], H[1, 0, 1] = 0.3, 0.1
    >>> from liftedilc.operators.block import CausalBlockToeplitz
    >>> from liftedilc.certification import norm_dense
    >>> from liftedilc.certification.witness import block_sinusoid_witness
    >>> w = block_sinusoid_witness(H, 0.0)
    >>> norm = norm_dense(CausalBlockToeplitz(H)).value
    >>> bool(w.lower <= norm), bool(w.lower > 0.999 * norm)
    (True, True)
    """
    N, p, _ = H.shape
    omega = float(omega)
    if n_taps is None:
        n_taps, _ = choose_block_taps(H, tail_rtol)
    n_taps = as_int(n_taps, "n_taps", minimum=1)
    if n_taps > N:
        raise ParameterError(f"n_taps must be at most N = {N}, got {n_taps}")
    Hn = H[:n_taps]
    x = peak_direction(Hn, omega) if direction is None else np.asarray(direction, complex)
    if x.shape != (p,) or not np.all(np.isfinite(x)):
        raise ParameterError(f"direction must be {p} finite complex numbers, got {x!r}")
    V = np.column_stack([vector_sinusoid(N, omega, x, 0.0),
                         vector_sinusoid(N, omega, x, math.pi / 2)])
    Y = ops.block_matvec(Hn, V)
    j = int(np.argmax([ops.norm2(Y[:, 0]), ops.norm2(Y[:, 1])]))
    phase = (0.0, math.pi / 2)[j]
    power_iterations = as_int(power_iterations, "power_iterations", minimum=0)
    v, y = V[:, j], Y[:, j]
    for _ in range(power_iterations):
        v = ops.block_rmatvec(Hn, y)
        v = v / ops.norm2(v)
        y = ops.block_matvec(Hn, v)
    # y is a computed T v (the allowance covers any order of the sums).
    ratio = ops.norm2(y) / ops.norm2(v)
    tail = float(block_tail_sums(H)[n_taps])
    allow = block_conv_allowance(Hn, N) + tail + 4 * N * p * UNIT_ROUNDOFF * ratio
    gen = {"kind": "block_sinusoid", "N": N, "omega": omega, "phase": phase,
           "window": "sine", "direction_real": [float(a) for a in x.real],
           "direction_imag": [float(a) for a in x.imag], "n_taps": int(n_taps),
           "power_iterations": power_iterations}
    return Witness(max(ratio - allow, 0.0), ratio, allow,
                   f"sine-windowed vector sinusoid (top right singular vector of the symbol) "
                   f"at w = {omega:.9g} rad/sample, {power_iterations} power iterations",
                   gen, None)


def rebuild_witness(T, generator: dict, vector=None) -> Witness:
    """Recompute a witness from its stored generator (used by certificate verification).

    Parameters
    ----------
    T : operator
        The operator the witness was made for.
    generator : dict
        ``Witness.generator``.
    vector : array_like, optional
        The stored vector, for kinds that are not rebuilt from numbers.

    Returns
    -------
    Witness
        The recomputed witness (its ``lower`` is recomputed, not read back).

    Raises
    ------
    ParameterError
        If a block witness is given a map without block column, or a stored-vector kind
        comes without ``vector``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.certification.witness import rebuild_witness
    >>> w = rebuild_witness(np.diag([3.0, 1.0]), {"kind": "lanczos"}, vector=[0.0, 2.0])
    >>> w.ratio, w.method
    (1.0, 'lanczos (stored vector)')
    """
    kind = generator.get("kind")
    if kind == "sinusoid":
        return sinusoid_witness(T, generator["omega"],
                                power_iterations=int(generator["power_iterations"]),
                                n_taps=generator.get("n_taps"))
    if kind == "block_sinusoid":
        H = ops.block_column(ops.square_operator(T))
        if H is None:
            raise ParameterError("a block_sinusoid witness needs a block causal Toeplitz map")
        x = np.asarray(generator["direction_real"], float) \
            + 1j * np.asarray(generator["direction_imag"], float)
        return block_sinusoid_witness(H, generator["omega"], direction=x,
                                      n_taps=int(generator["n_taps"]),
                                      power_iterations=int(generator["power_iterations"]))
    if vector is None:
        raise ParameterError(f"witness of kind {kind!r} needs its stored vector")
    return witness_from_vector(T, vector, method=f"{kind} (stored vector)",
                               generator=generator)


__all__ = ["Witness", "sinusoid", "sinusoid_witness", "witness_from_vector", "rebuild_witness",
           "block_sinusoid_witness", "block_conv_allowance"]
