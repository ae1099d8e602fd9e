r"""``[uncertainty] mode``: a flexible mode anywhere in a band, stated in a scenario file.

A generic scenario with a **continuous-time SISO** plant states one flexible mode of its
plant,

.. code-block:: toml

    [uncertainty]
    mode = { band_hz = [400.0, 500.0], zeta_min = 0.05, participation = [0.0, 0.1] }

meaning: the plant is ``P(s) (1 + p w_n^2 / (s^2 + 2 zeta w_n s + w_n^2))`` for **every**
natural frequency ``f_n = w_n / (2 pi)`` in ``band_hz``, every damping ``zeta >=
zeta_min`` (up to ``zeta_max``, default unbounded) and every participation ``p`` in
``participation`` (an interval of one sign, 0 allowed at an end: ``p > 0`` collocated,
``p < 0`` non-collocated). ``grid`` (a power of two, default
:data:`~liftedilc.flexible_mode.MODE_GRID`) and ``cell_hz`` (default
:data:`~liftedilc.flexible_mode.MODE_CELL_HZ`) set the proof's FFT grid and ``f_n``
cells. This module only checks and converts the table (:func:`mode_spec`); the proof
itself, :func:`liftedilc.flexible_mode.mode_condition` on the scenario's loop, is run by
:mod:`liftedilc.scenario.modeproof`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from liftedilc.errors import ParameterError
from liftedilc.flexible_mode import MODE_CELL_HZ, MODE_GRID, FlexibleMode
from liftedilc.scenario.parambox import _err, _number

#: The keys of the ``[uncertainty] mode`` table.
MODE_KEYS = ("band_hz", "zeta_min", "zeta_max", "participation", "grid", "cell_hz")

#: Smallest ``grid`` a scenario may ask for (a coarser FFT grid makes the cells too wide
#: for any lightly damped mode to be proven).
MODE_GRID_MIN = 2**10


@dataclass(frozen=True)
class ModeSpec:
    """The checked ``[uncertainty] mode``: the set of modes and the proof's grid.

    Parameters
    ----------
    mode : FlexibleMode
        The set of modes.
    grid : int
        FFT grid of the proof (a power of two).
    cell_hz : float
        Width of the ``f_n`` cells [Hz].

    Examples
    --------
    >>> from liftedilc.flexible_mode import FlexibleMode
    >>> from liftedilc.scenario.modespec import ModeSpec
    >>> ModeSpec(FlexibleMode((400.0, 500.0), 0.05, (0.0, 0.1)), 2**14, 2.0).describe()
    'f_n in [400, 500] Hz, zeta >= 0.05, participation in [0, 0.1] (collocated)'
    """

    mode: FlexibleMode
    grid: int
    cell_hz: float

    def describe(self) -> str:
        """The set in words: band, damping, participation and which side it is on."""
        m = self.mode
        (f0, f1), (p0, p1) = m.band_hz, m.participation
        zeta = (f"zeta >= {m.zeta_min:g}" if math.isinf(m.zeta_max)
                else f"zeta in [{m.zeta_min:g}, {m.zeta_max:g}]")
        side = "collocated" if max(p0, p1) > 0 else "non-collocated"
        return (f"f_n in [{f0:g}, {f1:g}] Hz, {zeta}, participation in [{p0:g}, {p1:g}] "
                f"({side})")


def _siso_continuous(plant, where: str, value, source: str) -> None:
    """The plant must be a continuous SISO model (the mode multiplies its response)."""
    if plant is None:
        raise _err(source, where, value, "needs a model [plant] (num/den, zeros/poles/gain "
                   "or A/B/C/D), not a measured impulse response")
    if plant.dt is not None:
        raise _err(source, where, value, f"multiplies a continuous-time plant, but [plant] "
                   f"dt = {plant.dt!r} makes it discrete: give the continuous model "
                   "(sampled by ZOH at [trial] dt)")
    d = plant.data
    if plant.form == "ss":
        n_in = len(d["B"][0]) if d["B"] and isinstance(d["B"][0], list) else 1
        n_out = len(d["C"]) if d["C"] and isinstance(d["C"][0], list) else 1
        mimo = n_in != 1 or n_out != 1
    elif plant.form == "tf":
        num = d["num"]
        mimo = bool(num) and isinstance(num[0], list) and (len(num), len(num[0])) != (1, 1)
    else:
        mimo = False                  # a zpk model is SISO
    if mimo:
        raise _err(source, where, value, "needs a SISO plant (one input, one output): the "
                   "mode proof is SISO only")


def _pair(value, where: str, source: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise _err(source, where, value, "must be [low, high]")
    lo, hi = (_number(v, where, source) for v in value)
    return lo, hi


def mode_spec(t: dict, plant, source: str, *, dt: float) -> ModeSpec | None:
    """Check ``[uncertainty] mode`` against the ``[plant]`` model and the sample time.

    Parameters
    ----------
    t : dict
        The ``[uncertainty]`` table as read.
    plant : SystemSpec or None
        The checked ``[plant]`` model.
    source : str
        The file name, for messages.
    dt : float
        The trial's sample time [s] (the band must lie below a quarter of ``1/dt``);
        keyword-only.

    Returns
    -------
    ModeSpec or None
        ``None`` when the table has no ``mode``.

    Raises
    ------
    ScenarioError
        For an unknown key, a band not ``0 < f1 <= f2 < 1/(4 dt)``, ``zeta_min <= 0``,
        ``zeta_max < zeta_min``, a participation of both signs (or ``[0, 0]``), a grid that
        is not a power of two ``>= 1024``, a measured, discrete or MIMO plant (naming the
        key and the value).

    Examples
    --------
    >>> from liftedilc.scenario.schema import SystemSpec
    >>> from liftedilc.scenario.modespec import mode_spec
    >>> plant = SystemSpec("tf", {"num": [314.0], "den": [1.0, 314.0]})
    >>> t = {"mode": {"band_hz": [400.0, 500.0], "zeta_min": 0.05,
    ...               "participation": [-0.1, 0.0]}}
    >>> mode_spec(t, plant, "f.toml", dt=1e-4).describe()
    'f_n in [400, 500] Hz, zeta >= 0.05, participation in [-0.1, 0] (non-collocated)'
    >>> t["mode"]["participation"] = [-0.1, 0.1]
    >>> mode_spec(t, plant, "f.toml", dt=1e-4)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: f.toml: [uncertainty] mode participation = [-0.1, 0.1]: \
must be an interval of one sign (0 allowed at one end): p > 0 collocated, p < 0 non-collocated
    """
    if "mode" not in t:
        return None
    m, where = t["mode"], "[uncertainty] mode"
    if not isinstance(m, dict) or not m:
        raise _err(source, where, m, "must be a table {band_hz = [f1, f2], zeta_min = z, "
                   "participation = [p1, p2]}")
    extra = sorted(set(m) - set(MODE_KEYS))
    if extra:
        raise _err(source, f"{where} {extra[0]}", m[extra[0]], "unknown key; valid: "
                   + ", ".join(MODE_KEYS))
    missing = [k for k in ("band_hz", "zeta_min", "participation") if k not in m]
    if missing:
        raise _err(source, where, m, "needs " + ", ".join(missing))
    _siso_continuous(plant, where, m, source)
    f0, f1 = _pair(m["band_hz"], f"{where} band_hz", source)
    quarter = 0.25 / dt
    if not 0 < f0 <= f1 < quarter:
        raise _err(source, f"{where} band_hz", m["band_hz"], f"must be 0 < f1 <= f2 < "
                   f"{quarter:g} Hz (a quarter of the sampling frequency: the alias bound "
                   "needs the band well below it)")
    z0 = _number(m["zeta_min"], f"{where} zeta_min", source)
    if not z0 > 0:
        raise _err(source, f"{where} zeta_min", m["zeta_min"], "must be > 0 (an undamped "
                   "mode has an unbounded response at f_n)")
    z1 = math.inf
    if "zeta_max" in m:
        z1 = _number(m["zeta_max"], f"{where} zeta_max", source)
        if not z1 >= z0:
            raise _err(source, f"{where} zeta_max", m["zeta_max"], f"must be >= zeta_min "
                       f"= {z0:g}")
    p0, p1 = _pair(m["participation"], f"{where} participation", source)
    if p0 > p1 or p0 * p1 < 0 or p0 == p1 == 0:
        raise _err(source, f"{where} participation", m["participation"], "must be an "
                   "interval of one sign (0 allowed at one end): p > 0 collocated, p < 0 "
                   "non-collocated")
    grid = _number(m.get("grid", MODE_GRID), f"{where} grid", source, cells=True)
    if grid < MODE_GRID_MIN or grid & (grid - 1):
        raise _err(source, f"{where} grid", m["grid"], f"must be a power of two >= "
                   f"{MODE_GRID_MIN}")
    cell = _number(m.get("cell_hz", MODE_CELL_HZ), f"{where} cell_hz", source)
    if not cell > 0:
        raise _err(source, f"{where} cell_hz", m["cell_hz"], "must be > 0")
    try:
        mode = FlexibleMode((f0, f1), z0, (p0, p1), z1)
    except ParameterError as exc:           # the checks above should leave nothing here
        raise _err(source, where, m, str(exc)) from exc
    return ModeSpec(mode, grid, cell)


__all__ = ["MODE_KEYS", "MODE_GRID_MIN", "ModeSpec", "mode_spec"]
