"""Measured data in CSV files: FRFs, impulse responses, references and trial signals.

Every file is plain comma-separated text: lines starting with ``#`` are comments, an
optional first line is a header whose column names may carry a unit in brackets
(``e [m]``), then one row per sample or frequency. The readers check the column count,
that every value is finite, the sample time (from the time column) and, when the header
states a unit, that it is the unit the scenario declares. Each problem raises one
:class:`~liftedilc.errors.ScenarioError` naming the file, the row and the value.

=====================  ==========================================================
FRF                    ``frequency [Hz], real, imaginary[, radius]``
impulse response       ``time [s], h``: the response to a unit input held for one
                       sample (ZOH pulse), so ``h_k`` are the Markov parameters
reference, trial data  ``time [s], value``
=====================  ==========================================================
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from liftedilc.errors import ScenarioError

#: Relative tolerance on the sample spacing of a time column.
DT_RTOL = 1e-6

_UNIT = re.compile(r"\[([^\]]*)\]")


@dataclass(frozen=True)
class Table:
    """The numbers of a CSV file, its header (may be empty) and the units in it.

    Made by :func:`read_table`.

    Parameters
    ----------
    values : ndarray, shape (rows, columns)
        The numbers, one row per data line.
    header : tuple of str
        The header cells (empty when the file has none).
    path : Path
        The file, for messages.
    lines : tuple of int
        The file line (1-based) of each data row.

    Examples
    --------
    >>> import numpy as np
    >>> from pathlib import Path
    >>> from liftedilc.scenario.data import Table
    >>> tab = Table(np.zeros((2, 2)), ("time [s]", "h [m/V]"), Path("h.csv"), (2, 3))
    >>> tab.unit(0), tab.unit(1), tab.line(1)
    ('s', 'm/V', 3)
    """

    values: np.ndarray
    header: tuple[str, ...]
    path: Path
    #: The file line (1-based) of each data row, for messages that name the line.
    lines: tuple[int, ...] = ()

    def line(self, row: int) -> int | None:
        """The file line of data row ``row`` (``None`` when not recorded)."""
        return self.lines[row] if row < len(self.lines) else None

    def unit(self, column: int) -> str | None:
        """The unit in brackets of a header column, ``None`` when not stated."""
        if column >= len(self.header):
            return None
        m = _UNIT.search(self.header[column])
        return m.group(1).strip() if m else None


def read_table(path: str | os.PathLike, columns: tuple[int, ...], what: str) -> Table:
    """Read a numeric CSV with one of the allowed column counts.

    Parameters
    ----------
    path : path
        The CSV file.
    columns : tuple of int
        The allowed column counts (every row must have the same one).
    what : str
        What the file holds (``"FRF"``), for messages.

    Returns
    -------
    Table
        The values, the header and the line of each row.

    Raises
    ------
    ScenarioError
        When the file is missing or unreadable, a row has a wrong column count, or a value
        is not a finite number (the message names the file, the row and the value).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.data import read_table
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "h.csv"
    >>> _ = p.write_text("# measured\\ntime [s], h\\n0.0, 0.0\\n0.01, 0.5\\n")
    >>> tab = read_table(p, (2,), "impulse response")
    >>> tab.values.tolist(), tab.header, tab.lines
    ([[0.0, 0.0], [0.01, 0.5]], ('time [s]', 'h'), (3, 4))
    >>> _ = p.write_text("0.0, 0.0\\n0.01, nan\\n")
    >>> read_table(p, (2,), "impulse response")
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: impulse response file ..., line 2: '0.01, nan' is not finite
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError as exc:
        raise ScenarioError(f"{what} file {path} does not exist") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{what} file {path} cannot be read: {exc}") from exc
    header: tuple[str, ...] = ()
    rows, where = [], []
    for lineno, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        cells = [c.strip() for c in text.split(",")]
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            if not rows and not header:
                header = tuple(cells)
                continue
            raise ScenarioError(f"{what} file {path}, line {lineno}: {text!r} is not a row of "
                                "numbers") from None
        if len(vals) not in columns:
            raise ScenarioError(f"{what} file {path}, line {lineno}: {len(vals)} columns, "
                                f"expected {' or '.join(map(str, columns))}")
        if not np.all(np.isfinite(vals)):
            raise ScenarioError(f"{what} file {path}, line {lineno}: {text!r} is not finite")
        rows.append(vals)
        where.append(lineno)
    if not rows:
        raise ScenarioError(f"{what} file {path} holds no data rows")
    if len({len(r) for r in rows}) > 1:
        raise ScenarioError(f"{what} file {path}: rows have different column counts")
    return Table(values=np.asarray(rows, dtype=float), header=header, path=path,
                 lines=tuple(where))


def check_unit(table: Table, column: int, expected: str, what: str) -> None:
    """A unit stated in the header must be the one the scenario declares.

    A column without a unit in brackets is accepted as it is.

    Parameters
    ----------
    table : Table
        The file read.
    column : int
        The column (0-based).
    expected : str
        The unit the scenario declares (``"m"``, ``"m/V"``).
    what : str
        What the file holds, for the message.

    Raises
    ------
    ScenarioError
        When the header states another unit.

    Examples
    --------
    >>> import numpy as np
    >>> from pathlib import Path
    >>> from liftedilc.scenario.data import Table, check_unit
    >>> tab = Table(np.zeros((1, 2)), ("time [s]", "e [mm]"), Path("e.csv"))
    >>> check_unit(tab, 0, "s", "error")
    >>> check_unit(tab, 1, "m", "error")
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: error file e.csv: column 'e [mm]' is in 'mm', the ...
    """
    unit = table.unit(column)
    if unit is not None and unit != expected:
        raise ScenarioError(f"{what} file {table.path}: column {table.header[column]!r} is in "
                            f"{unit!r}, the scenario's unit is {expected!r}")


def sample_time(t: np.ndarray, path: Path, what: str) -> float:
    """The uniform spacing of a time column (checked to ``DT_RTOL``).

    Parameters
    ----------
    t : ndarray
        The time column [s].
    path : Path
        The file, for messages.
    what : str
        What the file holds, for messages.

    Returns
    -------
    float
        The mean spacing [s].

    Raises
    ------
    ScenarioError
        For fewer than two rows, or steps that are not positive and equal to
        :data:`DT_RTOL` relative.

    Examples
    --------
    >>> import numpy as np
    >>> from pathlib import Path
    >>> from liftedilc.scenario.data import sample_time
    >>> sample_time(np.array([0.0, 0.5, 1.0]), Path("r.csv"), "reference")
    0.5
    """
    if t.size < 2:
        raise ScenarioError(f"{what} file {path}: needs at least two rows for a sample time")
    d = np.diff(t)
    dt = float(np.mean(d))
    if dt <= 0 or np.max(np.abs(d - dt)) > DT_RTOL * dt:
        raise ScenarioError(f"{what} file {path}: the time column is not uniformly spaced "
                            f"(steps from {d.min():.9g} to {d.max():.9g} s)")
    return dt


def read_signal(path: str | os.PathLike, *, N: int, dt: float, unit: str,
                what: str, channels: int = 1) -> np.ndarray:
    """A sampled signal ``time [s], value``: length ``N``, sample time ``dt``, its unit.

    With ``channels > 1`` (a MIMO signal) the file has one value column per channel and the
    result is stacked time-major, ``[x(0) all channels, x(1) all channels, ...]``.

    Parameters
    ----------
    path : path
        The CSV file.
    N : int
        Samples expected.
    dt : float
        Sample time expected [s].
    unit : str
        The unit of the values (checked against the header when it states one).
    what : str
        What the file holds, for messages.
    channels : int
        Value columns.

    Returns
    -------
    ndarray, shape (N * channels,)
        The values (time-major for several channels).

    Raises
    ------
    ScenarioError
        When the file cannot be read, has another length, sample time or unit.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from liftedilc.scenario.data import read_signal
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "e.csv"
    >>> _ = p.write_text("time [s], e [m]\\n0.0, 1e-3\\n0.01, 2e-3\\n0.02, 0.0\\n")
    >>> read_signal(p, N=3, dt=0.01, unit="m", what="error").tolist()
    [0.001, 0.002, 0.0]
    """
    tab = read_table(path, (channels + 1,), what)
    v = tab.values
    if v.shape[0] != N:
        raise ScenarioError(f"{what} file {tab.path}: {v.shape[0]} samples, the trial has "
                            f"N = {N}")
    got = sample_time(v[:, 0], tab.path, what)
    if abs(got - dt) > DT_RTOL * dt:
        raise ScenarioError(f"{what} file {tab.path}: sample time {got:.9g} s, the scenario's "
                            f"is {dt:.9g} s")
    for col in range(1, channels + 1):
        check_unit(tab, col, unit, what)
    return v[:, 1].copy() if channels == 1 else v[:, 1:].ravel().copy()


def write_signal(t0: float, *, dt: float, values: np.ndarray, name: str, unit: str,
                 channels: int = 1) -> str:
    """The CSV text of a sampled signal (the format :func:`read_signal` reads).

    ``channels > 1``: ``values`` stacked time-major, one column per channel
    (``name_1 [unit], name_2 [unit], ...``).

    Parameters
    ----------
    t0 : float
        Time of the first sample [s].
    dt : float
        Sample time [s].
    values : array_like
        The samples (time-major for several channels).
    name, unit : str
        Column name and unit written in the header.
    channels : int
        Value columns.

    Returns
    -------
    str
        The CSV text (every float written exactly, by ``repr``).

    Examples
    --------
    >>> from liftedilc.scenario.data import write_signal
    >>> print(write_signal(0.0, dt=0.5, values=[1.0, 2.0], name="e", unit="m"), end="")
    time [s], e [m]
    0.0, 1.0
    0.5, 2.0
    """
    if channels == 1:
        lines = [f"time [s], {name} [{unit}]"]
        lines += [f"{t0 + k * dt!r}, {float(x)!r}" for k, x in enumerate(values)]
        return "\n".join(lines) + "\n"
    X = np.asarray(values, float).reshape(-1, channels)
    lines = ["time [s], " + ", ".join(f"{name}_{i + 1} [{unit}]" for i in range(channels))]
    lines += [f"{t0 + k * dt!r}, " + ", ".join(repr(float(x)) for x in row)
              for k, row in enumerate(X)]
    return "\n".join(lines) + "\n"


def read_impulse(path: str | os.PathLike, unit: str) -> tuple[np.ndarray, float]:
    """Markov parameters ``h_0, h_1, ...`` and their sample time from ``time [s], h``.

    Parameters
    ----------
    path : path
        The CSV file (first sample at ``t = 0``).
    unit : str
        The plant's unit ``output/input`` (checked against the header).

    Returns
    -------
    h : ndarray
        The Markov parameters.
    dt : float
        Their sample time [s].

    Raises
    ------
    ScenarioError
        When the file cannot be read, is not uniformly sampled, does not start at 0, or
        states another unit.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.data import read_impulse
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "h.csv"
    >>> _ = p.write_text("time [s], h [m/V]\\n0.0, 0.0\\n0.01, 0.5\\n0.02, 0.25\\n")
    >>> h, dt = read_impulse(p, "m/V")
    >>> h.tolist(), dt
    ([0.0, 0.5, 0.25], 0.01)
    """
    tab = read_table(path, (2,), "impulse response")
    dt = sample_time(tab.values[:, 0], tab.path, "impulse response")
    if abs(tab.values[0, 0]) > DT_RTOL * dt:
        raise ScenarioError(f"impulse response file {tab.path}: the first sample must be at "
                            f"t = 0 (h_0), got t = {tab.values[0, 0]!r}")
    check_unit(tab, 1, unit, "impulse response")
    return tab.values[:, 1].copy(), dt


def read_frf(path: str | os.PathLike, *, dt: float, unit: str,
             radius: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(omega [rad/sample], response, radius)`` of a measured FRF.

    The frequencies (Hz) must be ascending in ``(0, 1/(2 dt)]``; ``radius`` (when given)
    overrides the file's fourth column (default 0: the measurement taken as exact).

    Parameters
    ----------
    path : path
        The CSV file: ``frequency [Hz], real, imaginary[, radius]``.
    dt : float
        The trial's sample time [s].
    unit : str
        The plant's unit ``output/input`` (checked against the header).
    radius : float, optional
        Uncertainty radius for every frequency (same unit as the response).

    Returns
    -------
    omega : ndarray
        Frequencies [rad/sample], in ``(0, pi]``.
    response : ndarray of complex
        The measured response.
    radius : ndarray
        The radius at each frequency.

    Raises
    ------
    ScenarioError
        When the file cannot be read, the frequencies are not ascending in the band, a
        unit differs, or a radius is negative.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.data import read_frf
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "frf.csv"
    >>> _ = p.write_text("frequency [Hz], re, im\\n10, 1.0, 0.0\\n50, 0.0, -0.5\\n")
    >>> om, G, rad = read_frf(p, dt=0.01, unit="1")
    >>> om.round(4).tolist(), G.tolist(), rad.tolist()
    ([0.6283, 3.1416], [(1+0j), -0.5j], [0.0, 0.0])
    """
    tab = read_table(path, (3, 4), "FRF")
    v = tab.values
    f = v[:, 0]
    nyq = 0.5 / dt
    bad = np.flatnonzero(np.diff(f) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ScenarioError(f"FRF file {tab.path}, line {tab.line(i)}: frequency {f[i]:g} Hz "
                            f"does not increase (line {tab.line(i - 1)} has {f[i - 1]:g} Hz); "
                            "the frequencies must be strictly ascending")
    if f[0] <= 0 or f[-1] > nyq * (1 + DT_RTOL):
        i = 0 if f[0] <= 0 else f.size - 1
        raise ScenarioError(f"FRF file {tab.path}, line {tab.line(i)}: frequency {f[i]:g} Hz "
                            f"is outside (0, {nyq:g}] Hz (the Nyquist frequency of dt = "
                            f"{dt:g} s)")
    for col in (1, 2):
        check_unit(tab, col, unit, "FRF")
    rad = v[:, 3] if v.shape[1] == 4 else np.zeros(f.size)
    if radius is not None:
        rad = np.full(f.size, float(radius))
    if np.any(rad < 0):
        raise ScenarioError(f"FRF file {tab.path}: the uncertainty radius must be >= 0")
    omega = np.minimum(2 * np.pi * f * dt, np.pi)
    return omega, v[:, 1] + 1j * v[:, 2], rad


__all__ = ["DT_RTOL", "Table", "read_table", "check_unit", "sample_time", "read_signal",
           "write_signal", "read_impulse", "read_frf"]
