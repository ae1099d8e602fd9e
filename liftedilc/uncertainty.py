"""Uncertainty models for robust monotonic convergence.

A learning law is designed on a nominal model ``G_hat``; the machine is some ``G`` near it.
Each model here says *which* ``G`` are admitted, in a form the robust condition of
:mod:`liftedilc.robust` can check exactly or bound rigorously:

* :class:`MultiplicativeWeight`: ``G = G_hat (1 + Delta W)`` with ``|Delta(e^{jw})| <= 1``
  (unmodelled dynamics; a weight rising to 1 where the model is not trusted). ``W`` is a
  python-control system (then bounded rigorously between grid points) or a table of
  ``(w, |W|)`` pairs, which is taken as an envelope: between two table points the larger
  of the two magnitudes is used (the table's author asserts nothing finer).
* :class:`InputDelay`: an unknown input delay of ``0 .. max_samples`` samples,
  ``G = G_hat z^-d``. A finite set: each delay is checked exactly.
* :class:`ParametricSet`: a finite set of plants (for example the corners and samples of a
  mass/resistance box). Each member is checked exactly; nothing is claimed *between*
  members.
* :class:`SensorGain`: a sensor (output) gain ``k`` in ``[low, high]``. For ILC on the
  setpoint of a unity-feedback loop it enters twice -- the loop sees ``k y`` and so does the
  learning law -- and the ILC plant becomes ``G_k = k G / (1 + (k - 1) G)`` exactly (``G``
  the loop's complementary sensitivity). The interval is **proven as a whole**: it is split
  into cells, each covered by its exactly checked centre member and a rigorous disk
  (:mod:`liftedilc.robust_members`).
* :class:`FRFData`: a measured frequency response with a per-frequency uncertainty radius
  ``|G - G_meas| <= radius``; evaluated at the measured frequencies only (a measurement
  says nothing between its points: the result says so).

The robust condition for the Q-filtered law ``u_{k+1} = Q(u_k + L e_k)`` with a
multiplicative disk around each exactly checked member ``G_m`` is

    sup_w |Q| (|1 - G_m L| + |G_m L W|) < 1,

the standard robust monotonic convergence condition (Bristow, Tharayil and Alleyne 2006,
IEEE Control Systems Magazine 26(3), Sec. "Robustness"; de Roover and Bosgra 2000 for the
lifted form).
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import DimensionError, ParameterError, SampleTimeError, SystemTypeError
from liftedilc.lifting import discretize

UNCERTAINTY_KINDS = ("multiplicative", "delay", "parametric", "frf", "sensor_gain")

#: Default number of cells a sensor-gain interval is split into (each cell is covered by
#: its centre member and a rigorous disk; more cells: a tighter cover, more members).
SENSOR_GAIN_CELLS = 4


def _discrete(system, dt: float | None, name: str) -> ct.StateSpace:
    if not isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(f"{name} must be a python-control system, got "
                              f"{type(system).__name__}")
    if ct.isctime(system, strict=True) and dt is None:
        raise SampleTimeError(f"{name} is continuous-time: give dt= (it is sampled by ZOH)")
    sysd = discretize(system, dt=dt) if dt is not None else ct.ss(system)
    if sysd.ninputs != 1 or sysd.noutputs != 1:
        raise DimensionError(f"{name} must be SISO, got {sysd.noutputs} x {sysd.ninputs}")
    return ct.ss(sysd)


@dataclass(frozen=True)
class EnvelopeIndex:
    """Which table points bound each interval: :meth:`MultiplicativeWeight.envelope_index`.

    ``om``: the table frequencies it was built on; ``shape``: the intervals' shape;
    ``groups``: per sparse-table level, ``(level, intervals, first, second)`` (the two
    overlapping runs of ``2**level`` table points whose maxima cover the intervals).
    """

    om: np.ndarray
    shape: tuple
    groups: tuple


@dataclass(frozen=True)
class MultiplicativeWeight:
    """``G = G_hat (1 + Delta W)``, ``|Delta| <= 1``: a python-control ``W`` or a table.

    Parameters
    ----------
    weight : control system, or tuple ``(omega, magnitude)``
        A discrete (or continuous, with ``dt``) stable system, or a table of frequencies in
        rad/sample (ascending, covering ``[0, pi]``) and magnitudes ``|W| >= 0``.
    dt : float, optional
        Sample time in seconds for a continuous ``weight`` (sampled by ZOH); keyword-only.
    name : str, optional
        Label shown in reports.

    Raises
    ------
    DimensionError
        A table tuple that is not ``(omega, magnitude)``, magnitudes of another length,
        or a system that is not SISO.
    ParameterError
        Table frequencies not strictly ascending or not covering ``[0, pi]``, a negative
        magnitude, or an unstable system.
    SampleTimeError
        A continuous-time system without ``dt``.
    SystemTypeError
        ``weight`` is neither a tuple nor a python-control system.

    Examples
    --------
    A table rising from 0.1 at DC to 0.5 at Nyquist; the envelope over an interval is the
    largest bracketing table magnitude:

    >>> import numpy as np
    >>> from liftedilc.uncertainty import MultiplicativeWeight
    >>> w = MultiplicativeWeight((np.array([0.0, 1.0, np.pi]), np.array([0.1, 0.2, 0.5])))
    >>> w.is_table
    True
    >>> w.envelope(np.array([0.0, 1.5]), np.array([0.5, 2.0])).tolist()
    [0.2, 0.5]
    """

    weight: object
    _: KW_ONLY
    dt: float | None = None
    name: str = "multiplicative weight"
    kind: str = field(default="multiplicative", init=False)

    def __post_init__(self):
        w = self.weight
        if isinstance(w, tuple):
            if len(w) != 2:
                raise DimensionError("a weight table is (omega, magnitude), got a tuple of "
                                     f"{len(w)}")
            om = as_vector(w[0], "weight omega")
            mag = as_vector(w[1], "weight magnitude", length=om.size)
            if np.any(np.diff(om) <= 0):
                raise ParameterError("weight table frequencies must be strictly ascending")
            if om[0] > 0 or om[-1] < np.pi:
                raise ParameterError(
                    f"the weight table must cover [0, pi] rad/sample, got [{om[0]:.6g}, "
                    f"{om[-1]:.6g}]")
            if np.any(mag < 0):
                raise ParameterError(f"weight magnitudes must be >= 0, got {mag.min():.6g}")
            object.__setattr__(self, "weight", (om, mag))
        else:
            sysd = _discrete(w, self.dt, "weight")
            poles = np.linalg.eigvals(np.asarray(sysd.A, float)) if sysd.nstates else []
            if len(poles) and np.max(np.abs(poles)) >= 1:
                raise ParameterError(f"the weight must be stable, it has a pole at "
                                     f"|z| = {np.max(np.abs(poles)):.6g}")
            object.__setattr__(self, "weight", sysd)

    @property
    def is_table(self) -> bool:
        return isinstance(self.weight, tuple)

    def envelope(self, lo: np.ndarray, hi: np.ndarray, *,
                 index: EnvelopeIndex | None = None) -> np.ndarray:
        """An upper bound on ``|W|`` over each interval ``[lo_i, hi_i]`` (tables only).

        The maximum of the table points bracketing the interval and of every table point
        inside it (a sparse table of running maxima: no loop over intervals). ``index``:
        :meth:`envelope_index` of the same intervals on a table with the same frequencies
        (the index depends on the frequencies only, so members whose tables share them
        share it; the result is the same as without it).
        """
        om, mag = self.weight
        if index is None:
            index = self.envelope_index(lo, hi)
        elif index.om is not om and not np.array_equal(index.om, om):
            raise ParameterError("the envelope index was built on another table's frequencies")
        levels = self.__dict__.get("_levels")
        if levels is None:
            # Built once per weight: a robust check asks for envelopes many times.
            levels = [mag]
            while 2 ** len(levels) <= om.size:
                prev, h = levels[-1], 2 ** (len(levels) - 1)
                levels.append(np.maximum(prev[:-h], prev[h:]))
            object.__setattr__(self, "_levels", levels)
        out = np.empty(index.shape)
        for lev, k, a, b in index.groups:
            t = levels[lev]
            out[k] = np.maximum(t[a], t[b])
        return out

    def envelope_index(self, lo: np.ndarray, hi: np.ndarray) -> EnvelopeIndex:
        """The table points of each interval ``[lo_i, hi_i]`` for :meth:`envelope`."""
        om = self.weight[0]
        lo = np.clip(np.asarray(lo, dtype=float), 0.0, np.pi)
        hi = np.clip(np.asarray(hi, dtype=float), 0.0, np.pi)
        i0 = np.clip(np.searchsorted(om, lo, side="right") - 1, 0, om.size - 1)
        i1 = np.clip(np.searchsorted(om, hi, side="left"), 0, om.size - 1)
        i1 = np.maximum(i1, i0)
        span = i1 - i0 + 1
        j = np.floor(np.log2(span)).astype(int)
        groups = []
        for lev in np.unique(j):
            k = j == lev
            groups.append((int(lev), k, i0[k], i1[k] - 2**int(lev) + 1))
        return EnvelopeIndex(om, i0.shape, tuple(groups))

    def record(self) -> dict:
        if self.is_table:
            om, mag = self.weight
            return {"kind": self.kind, "name": self.name, "table": {
                "omega": om.tolist(), "magnitude": mag.tolist()}}
        s = self.weight
        return {"kind": self.kind, "name": self.name, "system": {
            "A": np.asarray(s.A, float).tolist(), "B": np.asarray(s.B, float).tolist(),
            "C": np.asarray(s.C, float).tolist(), "D": np.asarray(s.D, float).tolist(),
            "dt": float(s.dt)}}


def shared_envelope(weight: MultiplicativeWeight, lo, hi, cache: dict, key) -> np.ndarray:
    """``weight.envelope(lo, hi)``, its index shared through ``cache`` by every table
    with the same frequencies (the members' cell disks share them).

    ``key`` names the intervals: the caller gives the same ``key`` only for the same
    ``lo`` and ``hi``. The result is that of :meth:`MultiplicativeWeight.envelope`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.uncertainty import MultiplicativeWeight, shared_envelope
    >>> om = np.array([0.0, 1.0, np.pi])
    >>> a = MultiplicativeWeight((om, np.array([0.1, 0.2, 0.5])))
    >>> b = MultiplicativeWeight((om, np.array([0.3, 0.1, 0.1])))
    >>> cache, lo, hi = {}, np.array([0.0, 1.5]), np.array([0.5, 2.0])
    >>> [shared_envelope(w, lo, hi, cache, "cells").tolist() for w in (a, b)]
    [[0.2, 0.5], [0.3, 0.1]]
    >>> len(cache["cells"])                              # one index for both tables
    1
    """
    om = weight.weight[0]
    entries = cache.setdefault(key, [])
    for idx in entries:
        if idx.om is om or (idx.om.shape == om.shape and np.array_equal(idx.om, om)):
            return weight.envelope(lo, hi, index=idx)
    idx = weight.envelope_index(lo, hi)
    entries.append(idx)
    return weight.envelope(lo, hi, index=idx)


@dataclass(frozen=True)
class InputDelay:
    """An unknown input delay of ``0 .. max_samples`` samples (each checked exactly).

    Parameters
    ----------
    max_samples : int
        Largest delay in samples (``>= 0``); every delay ``0, 1, ..., max_samples`` is a
        member.
    name : str, optional
        Label shown in reports.

    Raises
    ------
    ParameterError
        ``max_samples`` negative or not an integer.

    Examples
    --------
    >>> from liftedilc.uncertainty import InputDelay
    >>> InputDelay(2).delays
    (0, 1, 2)
    """

    max_samples: int
    name: str = "input delay"
    kind: str = field(default="delay", init=False)

    def __post_init__(self):
        object.__setattr__(self, "max_samples", as_int(self.max_samples, "max_samples",
                                                       minimum=0))

    @property
    def delays(self) -> tuple[int, ...]:
        return tuple(range(self.max_samples + 1))

    def record(self) -> dict:
        return {"kind": self.kind, "name": self.name, "max_samples": self.max_samples}


@dataclass(frozen=True)
class ParametricSet:
    """A finite set of plants, each checked exactly (nothing is claimed between members).

    Parameters
    ----------
    plants : sequence of control systems
        SISO discrete systems, or continuous ones sampled by ZOH at ``dt`` (a single
        system is taken as a set of one).
    dt : float, optional
        Sample time in seconds for continuous members; keyword-only.
    labels : sequence of str, optional
        Names of the members (e.g. ``"mass x0.7"``), shown in reports (default
        ``"member 0"``, ``"member 1"``, ...).
    name : str, optional
        Label shown in reports.
    radii : sequence of MultiplicativeWeight or None, optional
        Per member, an additive disk ``|G - G_m(e^{jw})| <= r(w)`` given as a weight
        *table* (``None``: the member alone). Empty (default): no disks.

    Raises
    ------
    ParameterError
        No plants.
    DimensionError
        As many labels or radii as plants not given, or a member not SISO.
    SystemTypeError
        A member that is not a python-control system, or a radius that is not a
        MultiplicativeWeight table.
    SampleTimeError
        A continuous member without ``dt``.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.uncertainty import ParametricSet
    >>> s = ParametricSet([ct.tf([0.5], [1, -0.5], 1.0), ct.tf([0.6], [1, -0.5], 1.0)],
    ...                   labels=["gain 0.5", "gain 0.6"])
    >>> s.labels, len(s.plants), s.plants[0].dt
    (('gain 0.5', 'gain 0.6'), 2, 1.0)
    """

    plants: tuple
    _: KW_ONLY
    dt: float | None = None
    labels: tuple = ()
    name: str = "parametric set"
    #: Optional, per member: an additive disk ``|G - G_m(e^{jw})| <= r(w)`` given as a
    #: :class:`MultiplicativeWeight` table (``None``: the member alone). A covered
    #: parameter cell (:mod:`liftedilc.parameter_box`) is its centre with such a disk.
    radii: tuple = ()
    kind: str = field(default="parametric", init=False)

    def __post_init__(self):
        plants = tuple(self.plants) if not isinstance(self.plants, (ct.StateSpace,
                                                                    ct.TransferFunction)) \
            else (self.plants,)
        if not plants:
            raise ParameterError("a parametric set needs at least one plant")
        disc = tuple(_discrete(p, self.dt, f"plants[{i}]") for i, p in enumerate(plants))
        labels = tuple(str(s) for s in self.labels) or tuple(f"member {i}"
                                                              for i in range(len(disc)))
        if len(labels) != len(disc):
            raise DimensionError(f"{len(labels)} labels for {len(disc)} plants")
        radii = tuple(self.radii)
        if radii and len(radii) != len(disc):
            raise DimensionError(f"{len(radii)} radii for {len(disc)} plants")
        if any(r is not None and not (isinstance(r, MultiplicativeWeight) and r.is_table)
               for r in radii):
            raise SystemTypeError("a member's radius must be a MultiplicativeWeight table "
                                  "or None")
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "plants", disc)
        object.__setattr__(self, "labels", labels)

    def record(self) -> dict:
        return {"kind": self.kind, "name": self.name, "labels": list(self.labels),
                "plants": [{"A": np.asarray(s.A, float).tolist(),
                            "B": np.asarray(s.B, float).tolist(),
                            "C": np.asarray(s.C, float).tolist(),
                            "D": np.asarray(s.D, float).tolist(), "dt": float(s.dt)}
                           for s in self.plants],
                "radii": [None if r is None else r.record()["table"] for r in self.radii]}


@dataclass(frozen=True)
class FRFData:
    """A measured frequency response with a per-frequency uncertainty radius.

    Parameters
    ----------
    omega : array_like
        Frequencies in rad/sample, strictly ascending, in ``[0, pi]``.
    response : array_like of complex
        Measured ``G(e^{jw})``, one value per frequency.
    radius : array_like or float, optional
        ``|G - G_meas| <= radius`` at each frequency (default 0: the measurement is exact).
    name : str, optional
        Label shown in reports.

    Raises
    ------
    ParameterError
        Frequencies not strictly ascending in ``[0, pi]``, or a negative or non-finite
        radius.
    DimensionError
        ``response`` not one finite value per frequency.

    Examples
    --------
    >>> from liftedilc.uncertainty import FRFData
    >>> d = FRFData([0.1, 1.0], [1.0 - 0.1j, 0.5 - 0.5j], radius=0.05)
    >>> d.radius.tolist(), round(float(abs(d.response[1])), 6)
    ([0.05, 0.05], 0.707107)
    """

    omega: np.ndarray
    response: np.ndarray
    radius: np.ndarray | float = 0.0
    name: str = "measured FRF"
    kind: str = field(default="frf", init=False)

    def __post_init__(self):
        om = as_vector(self.omega, "omega")
        if np.any(np.diff(om) <= 0) or om[0] < 0 or om[-1] > np.pi:
            raise ParameterError("FRF frequencies must be ascending in [0, pi] rad/sample")
        resp = np.asarray(self.response, dtype=complex).ravel()
        if resp.size != om.size or not np.all(np.isfinite(resp)):
            raise DimensionError(f"response must be {om.size} finite complex values, got "
                                 f"{resp.size}")
        rad = np.broadcast_to(np.asarray(self.radius, dtype=float), om.shape).copy()
        if np.any(rad < 0) or not np.all(np.isfinite(rad)):
            raise ParameterError("the FRF uncertainty radius must be finite and >= 0")
        object.__setattr__(self, "omega", om)
        object.__setattr__(self, "response", resp)
        object.__setattr__(self, "radius", rad)

    def record(self) -> dict:
        return {"kind": self.kind, "name": self.name, "omega": self.omega.tolist(),
                "real": self.response.real.tolist(), "imag": self.response.imag.tolist(),
                "radius": self.radius.tolist()}


@dataclass(frozen=True)
class SensorGain:
    """A sensor (output) gain ``k`` anywhere in ``[low, high]``, proven over the interval.

    Parameters
    ----------
    low, high : float
        The interval of ``k`` (``0 < low <= high``; ``1`` is the nominal sensor).
    cells : int
        Cells the interval is split into; each is covered by its centre member and a disk.
    closed_loop : bool
        ``True`` (default): the ILC plant is the unity-feedback loop ``G = P K / (1 + P K)``
        from setpoint to measured output, so ``G_k = k G / (1 + (k - 1) G)`` (the gain acts
        in the loop and on the error the law sees). ``False``: an ILC plant without a loop
        around the sensor, ``G_k = k G``.
    name : str, optional
        Label shown in reports.

    Raises
    ------
    ParameterError
        A bound that is not a positive finite number, ``high < low``, or ``cells < 1``.

    Examples
    --------
    >>> from liftedilc.uncertainty import SensorGain
    >>> SensorGain(0.9, 1.1).cell_centres()
    (0.925, 0.975, 1.025, 1.075)
    """

    low: float
    high: float
    cells: int = SENSOR_GAIN_CELLS
    closed_loop: bool = True
    name: str = "sensor gain"
    kind: str = field(default="sensor_gain", init=False)

    def __post_init__(self):
        for k in ("low", "high"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) \
                    or v <= 0:
                raise ParameterError(f"sensor gain {k} must be a positive number, got {v!r}")
            object.__setattr__(self, k, float(v))
        if self.high < self.low:
            raise ParameterError(f"sensor gain interval [{self.low:g}, {self.high:g}] is "
                                 "empty (high < low)")
        object.__setattr__(self, "cells", as_int(self.cells, "cells", minimum=1))

    def cell_edges(self) -> np.ndarray:
        return np.linspace(self.low, self.high, self.cells + 1)

    def cell_centres(self) -> tuple[float, ...]:
        e = self.cell_edges()
        return tuple(float(round(x, 12)) for x in 0.5 * (e[:-1] + e[1:]))

    def record(self) -> dict:
        return {"kind": self.kind, "name": self.name, "low": self.low, "high": self.high,
                "cells": self.cells, "closed_loop": self.closed_loop}


def uncertainty_from_record(rec: dict):
    """Rebuild an uncertainty model from its :meth:`record` (for certificate verification).

    Parameters
    ----------
    rec : dict
        A record as written by the model's ``record()`` (a ``"kind"`` key and the model's
        fields).

    Returns
    -------
    MultiplicativeWeight, InputDelay, ParametricSet, SensorGain or FRFData
        The model the record describes.

    Raises
    ------
    ParameterError
        An unknown ``kind``, or ``"box"`` (a parameter box is rebuilt from its scenario,
        not from its record).

    Examples
    --------
    >>> from liftedilc.uncertainty import InputDelay, uncertainty_from_record
    >>> uncertainty_from_record(InputDelay(3).record()) == InputDelay(3)
    True
    """
    kind = rec.get("kind")
    if kind == "delay":
        return InputDelay(rec["max_samples"], name=rec.get("name", "input delay"))
    if kind == "multiplicative":
        if "table" in rec:
            t = rec["table"]
            return MultiplicativeWeight((np.asarray(t["omega"]), np.asarray(t["magnitude"])),
                                        name=rec.get("name", "multiplicative weight"))
        s = rec["system"]
        return MultiplicativeWeight(ct.ss(s["A"], s["B"], s["C"], s["D"], s["dt"]),
                                    name=rec.get("name", "multiplicative weight"))
    if kind == "parametric":
        plants = [ct.ss(p["A"], p["B"], p["C"], p["D"], p["dt"]) for p in rec["plants"]]
        radii = tuple(None if r is None else MultiplicativeWeight(
            (np.asarray(r["omega"]), np.asarray(r["magnitude"])))
            for r in rec.get("radii", ()))
        return ParametricSet(tuple(plants), labels=tuple(rec["labels"]),
                             name=rec.get("name", "parametric set"), radii=radii)
    if kind == "sensor_gain":
        return SensorGain(rec["low"], rec["high"], rec.get("cells", SENSOR_GAIN_CELLS),
                          rec.get("closed_loop", True), name=rec.get("name", "sensor gain"))
    if kind == "frf":
        return FRFData(np.asarray(rec["omega"]),
                       np.asarray(rec["real"]) + 1j * np.asarray(rec["imag"]),
                       np.asarray(rec["radius"]), name=rec.get("name", "measured FRF"))
    if kind == "box":
        raise ParameterError("a parameter box's record names its vertices, not their disks: "
                             "rebuild it from the scenario's [uncertainty] box (liftedilc "
                             "verify DIR does)")
    raise ParameterError(f"unknown uncertainty kind {kind!r}; valid: {UNCERTAINTY_KINDS}")


__all__ = ["UNCERTAINTY_KINDS", "SENSOR_GAIN_CELLS", "MultiplicativeWeight", "InputDelay",
           "ParametricSet", "FRFData", "SensorGain", "uncertainty_from_record"]
