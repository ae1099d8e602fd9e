"""The data every synthesis starts from: plants, the Q weight, frequency grids, tap bounds.

A design plant is kept as the discrete system, its relative-degree shift ``r`` and the
realization of the *shifted* impulse response ``g_k = h_{r+k}`` (the lifted convention of
:mod:`liftedilc.lifting`, ``docs/theory/lifting.md``). Frequency responses come from
:mod:`liftedilc.operators.frequency`, the one implementation every module uses.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive, as_vector
from liftedilc.errors import (
    DimensionError,
    NonFiniteError,
    ParameterError,
    SampleTimeError,
    SystemTypeError,
    UnstableLoopError,
)
from liftedilc.lifting import LiftedSystem, lift_siso
from liftedilc.operators.frequency import fir_frequency_response, realization_frequency_response
from liftedilc.operators.statespace import Realization, invariant_zeros, markov_parameters
from liftedilc.operators.toeplitz import CausalToeplitz, Toeplitz

from .defaults import POLE_TOL

_SYSTEMS = (ct.StateSpace, ct.TransferFunction)


@dataclass(frozen=True)
class _Plant:
    system: ct.StateSpace
    shift: int
    real: Realization  # shifted: impulse response g_k = h_{shift+k}
    dt: float


def _prepare_plant(system, dt, name: str) -> _Plant:
    if isinstance(system, LiftedSystem):
        return _Plant(system.system, system.shift, system.realization, system.dt)
    if not isinstance(system, _SYSTEMS):
        raise SystemTypeError(
            f"{name} must be a control.StateSpace, control.TransferFunction or LiftedSystem, "
            f"got {type(system).__name__}")
    lifted = lift_siso(system, 1, dt=dt)
    return _Plant(lifted.system, lifted.shift, lifted.realization, lifted.dt)


def _prepare_plants(plants, dt, name: str) -> list[_Plant]:
    """One plant or a non-empty sequence of plants sharing one sample time."""
    if isinstance(plants, (*_SYSTEMS, LiftedSystem)):
        out = [_prepare_plant(plants, dt, name)]
    elif isinstance(plants, Sequence) and not isinstance(plants, (str, bytes)):
        if len(plants) == 0:
            raise ParameterError(f"{name} must not be an empty sequence")
        out = [_prepare_plant(p, dt, f"{name}[{i}]") for i, p in enumerate(plants)]
    else:
        raise SystemTypeError(
            f"{name} must be a python-control system, a LiftedSystem or a sequence of them, "
            f"got {type(plants).__name__}")
    dt0 = out[0].dt
    for i, p in enumerate(out):
        if not np.isclose(p.dt, dt0, rtol=1e-12, atol=0):
            raise SampleTimeError(
                f"{name}[{i}] has sample time {p.dt}, but {name}[0] has {dt0}; all plants "
                "must share one sample time")
    return out


def _design_plants(systems, shifts, dt: float) -> list[_Plant]:
    """The plants a design was made for, rebuilt from its record."""
    return [_Plant(s, r, lift_siso(s, 1, shift=r).realization, dt)
            for s, r in zip(systems, shifts, strict=True)]


def _check_same_dt(plants: list[_Plant], dt: float, name: str, other: str) -> None:
    for i, p in enumerate(plants):
        if not np.isclose(p.dt, dt, rtol=1e-12, atol=0):
            raise SampleTimeError(f"{name}[{i}] has sample time {p.dt}, {other} {dt}")


def _is_stable(real: Realization) -> bool:
    poles = real.poles()
    return not poles.size or bool(np.max(np.abs(poles)) < 1 - POLE_TOL)


def _check_stable(plants: list[_Plant], name: str) -> None:
    for i, p in enumerate(plants):
        if not _is_stable(p.real):
            poles = p.real.poles()
            k = int(np.argmax(np.abs(poles)))
            raise UnstableLoopError(
                f"{name}[{i}] has a pole at z = {complex(poles[k]):.6g} (|z| = "
                f"{abs(poles[k]):.6g} >= 1): its frequency response does not describe the "
                "trial; close a stabilizing loop first (ILC acts on the closed loop) or use "
                "method='lifted'")


def _markov(p: _Plant, n: int) -> np.ndarray:
    r = p.real
    return markov_parameters(r.A, r.B, r.C, r.D, n)


class _Weight:
    """The optional Q filter: a discrete python-control system or FIR ``(taps, lead)``."""

    def __init__(self, Q, dt: float):
        self.source = Q
        if isinstance(Q, _SYSTEMS):
            self.real = lift_siso(Q, 1, dt=dt, shift=0).realization
            self.taps = None
            self.lead = 0
            self.stable = _is_stable(self.real)
            self.causal = True
        elif isinstance(Q, tuple) and len(Q) == 2:
            self.real = None
            self.taps = as_vector(Q[0], "Q taps")
            self.lead = as_int(Q[1], "Q lead", minimum=0)
            self.stable = True
            self.causal = self.lead == 0
        else:
            raise SystemTypeError(
                "Q must be None, a discrete python-control system or a tuple (taps, lead), "
                f"got {type(Q).__name__}")

    def response(self, omega: np.ndarray) -> np.ndarray:
        if self.real is not None:
            return realization_frequency_response(self.real, omega)
        return fir_frequency_response(self.taps, self.lead, omega)

    def at(self, z: complex) -> complex:
        """``Q(z)`` off the unit circle (the causal-limit bound ``|Q(z0)|``)."""
        if self.real is not None:
            r = self.real
            if r.order == 0:
                return complex(r.D)
            return complex((r.C @ np.linalg.solve(z * np.eye(r.order) - r.A, r.B)).item() + r.D)
        k = np.arange(self.taps.size) - self.lead
        return complex(np.sum(self.taps * z ** (-k.astype(float))))

    def lifted(self, N: int) -> np.ndarray:
        if self.real is not None:
            return CausalToeplitz(self.real.markov(N)).to_dense()
        return Toeplitz(self.taps, self.lead, N).to_dense()


def _optional_weight(Q, dt: float) -> _Weight | None:
    return None if Q is None else _Weight(Q, dt)


def _grid(grid, name: str = "grid") -> np.ndarray:
    """``grid`` points uniform on [0, pi], or the given frequencies (sorted)."""
    if isinstance(grid, numbers.Integral) and not isinstance(grid, bool):
        M = as_int(grid, name, minimum=2)
        return np.linspace(0.0, np.pi, M)
    omega = as_vector(grid, name)
    if np.any(omega < 0) or np.any(omega > np.pi):
        bad = omega[(omega < 0) | (omega > np.pi)][0]
        raise ParameterError(
            f"{name} frequencies must lie in [0, pi] rad/sample (real filters are symmetric), "
            f"got {bad}")
    return np.sort(omega)


def _dense_grid(omega: np.ndarray, factor: int) -> np.ndarray:
    # Uniform and denser than the design grid, plus the design grid itself.
    n = max(factor * omega.size, 2)
    return np.union1d(np.linspace(0.0, np.pi, n), omega)


def _violators(vals: np.ndarray, level: float, omega: np.ndarray, have: np.ndarray):
    """Check-grid frequencies at local maxima above ``level`` not yet in the design grid.

    ``vals`` has one row per plant (the worst over plants is used), one column per ``omega``.
    """
    worst = vals.max(axis=0)
    left = np.concatenate([[True], worst[1:] >= worst[:-1]])
    right = np.concatenate([worst[:-1] >= worst[1:], [True]])
    new = omega[left & right & (worst > level)]
    return np.setdiff1d(new, have)


def _resonance_points(reals, omega: np.ndarray, offsets) -> np.ndarray:
    """Design points at the lightly damped poles and zeros of the realizations ``reals``.

    A pole or zero ``z`` with ``0.5 < |z|`` and ``||z| - 1|`` below the grid spacing makes a
    peak (or notch) narrower than the grid: points ``angle(z) + k ||z| - 1|``, ``k`` in
    ``offsets``, clipped to ``[0, pi]``.
    """
    spacing = float(np.max(np.diff(omega))) if omega.size > 1 else np.pi
    pts = []
    for real in reals:
        A = np.asarray(real.A, dtype=float)
        roots = np.linalg.eigvals(A) if A.size else np.zeros(0)
        roots = np.concatenate([roots, invariant_zeros(real)])
        for z in roots:
            width = abs(abs(z) - 1.0)
            if abs(z) > 0.5 and 0.0 < width < spacing and np.isfinite(z):
                pts.append(abs(np.angle(z)) + width * np.asarray(offsets))
    if not pts:
        return np.zeros(0)
    return np.unique(np.clip(np.concatenate(pts), 0.0, np.pi))


def _fir_matrix(n_taps: int, lead: int, omega: np.ndarray) -> np.ndarray:
    """``Phi`` with ``Phi @ taps = L(e^{jw})``: the linear map the solver works with."""
    k = np.arange(n_taps) - lead
    return np.exp(-1j * np.outer(omega, k))


def _causal_part(taps: np.ndarray, dt: float | None) -> ct.TransferFunction | None:
    """``z^-lead L(z) = sum_j taps[j] z^-j`` as a transfer function (``None`` without dt)."""
    if dt is None:
        return None
    den = np.zeros(taps.size)
    den[0] = 1.0
    return ct.tf(taps.copy(), den, dt)


def _tap_bounds(tap_bounds, n_taps: int):
    """``(lower, upper)`` arrays of length ``n_taps`` (``-inf``/``inf`` for no bound)."""
    if tap_bounds is None:
        return None
    if not isinstance(tap_bounds, (tuple, list)):
        raise SystemTypeError(
            f"tap_bounds must be a pair (lower, upper) of scalars or arrays, got {tap_bounds!r}")
    if len(tap_bounds) != 2:
        raise DimensionError(
            f"tap_bounds must be a pair (lower, upper), got {len(tap_bounds)} entries")
    out = []
    for side, val, default in (("lower", tap_bounds[0], -np.inf),
                               ("upper", tap_bounds[1], np.inf)):
        if val is None:
            out.append(np.full(n_taps, default))
            continue
        arr = np.asarray(val, dtype=float)
        if arr.ndim == 0:
            arr = np.full(n_taps, float(arr))
        if arr.shape != (n_taps,):
            raise DimensionError(
                f"tap_bounds {side} must be a scalar or have length {n_taps}, got shape "
                f"{arr.shape}")
        if np.any(np.isnan(arr)):
            raise NonFiniteError(f"tap_bounds {side} contains NaN")
        out.append(arr)
    lo, hi = out
    if np.any(lo > hi):
        j = int(np.flatnonzero(lo > hi)[0])
        raise ParameterError(
            f"tap_bounds: lower bound {lo[j]} exceeds upper bound {hi[j]} at tap {j}")
    return lo, hi


def _scaled_bounds(bounds, scale: float):
    """Tap bounds in the solver's scaled variable ``x = scale * taps``."""
    return None if bounds is None else (bounds[0] * scale, bounds[1] * scale)


def _positive(value, name: str) -> float:
    """A finite number > 0; out of range is a :class:`ParameterError` (a value, not a shape)."""
    try:
        return as_positive(value, name)
    except DimensionError as exc:
        raise ParameterError(str(exc)) from None


def _count(value, name: str, minimum: int) -> int:
    """An integer option >= ``minimum`` that is a number, not a size (ParameterError)."""
    try:
        return as_int(value, name, minimum=minimum)
    except DimensionError as exc:
        raise ParameterError(str(exc)) from None
