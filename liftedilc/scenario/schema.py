"""The generic scenario file (TOML): every key, its unit, its default and its check.

A generic scenario describes *your* plant: a model (``tf``, ``zpk`` or ``ss``), or a measured
impulse response, optionally a measured FRF, an inner feedback loop, a learning law, an
uncertainty model, limits, noise, a reference and the trial. The schema with units and
defaults is documented in ``docs/command-line.md`` (section "Generic scenario files").
Every table is checked for unknown keys (a typo must not fall back to a default) and every
malformed value raises one :class:`~liftedilc.errors.ScenarioError` naming the file, the
key and the value. Paths are relative to the scenario file.

Parsing here only checks and converts values; :mod:`liftedilc.scenario.build` turns them
into systems, lifted operators and laws.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path

from liftedilc.errors import ScenarioError
from liftedilc.scenario.modespec import mode_spec
from liftedilc.scenario.noreset_keys import noreset_options
from liftedilc.scenario.parambox import box_spec

SCHEMA_VERSION = 1

#: The law families a scenario can name (``[law] type``).
LAW_TYPES = ("p", "pd", "current-iteration", "q-filtered", "norm-optimal", "fir")

#: Reference shapes (``[reference] type``).
REFERENCE_TYPES = ("step", "harmonic", "csv")

_SYSTEM_KEYS = {"num", "den", "zeros", "poles", "gain", "A", "B", "C", "D", "dt"}
_TABLES = {
    "plant": _SYSTEM_KEYS | {"impulse", "frf", "shift", "input_unit", "output_unit"},
    "loop": _SYSTEM_KEYS,
    "law": {"type", "kp", "kd", "lead", "P", "Q", "taps", "q_cutoff", "q_order", "zero_phase",
            "q_notches", "we",
            "wdu", "wu", "window"},
    "uncertainty": {"delay", "weight", "members", "frf_radius", "sensor_gain", "sensor_cells",
                    "box", "box_cells", "mode"},
    "limits": {"u_max", "du_max"},
    "noise": {"sigma"},
    "reference": {"type", "amplitude", "frequency", "start", "file"},
    "trial": {"N", "dt", "trials", "reset"},
    # No reset and periodic disturbances: checked by liftedilc.scenario.noreset.
    "disturbance": {"type", "amplitude", "rpm", "frequency", "phase", "B"},
    "learn": {"tolerance"},
    "synthesis": {"causal_taps", "lead", "q_cutoffs_hz", "band_hz", "q_order", "max_gain",
                  "notch_bands_hz", "notch_depth", "auto_notch"},
}
_TOP = {"schema", "name"}


@dataclass(frozen=True)
class SystemSpec:
    """A linear system as written in the file: ``form`` is ``"tf"``, ``"zpk"`` or ``"ss"``.

    ``dt`` is the system's own sample time (discrete) or ``None`` (continuous, sampled at
    the trial's ``dt``: ZOH for a plant, Tustin for a controller). Made by
    :func:`parse_generic`; :func:`liftedilc.scenario.build.system` turns it into a
    python-control system.

    Parameters
    ----------
    form : str
        ``"tf"`` (``num``, ``den``), ``"zpk"`` (``zeros``, ``poles``, ``gain``) or ``"ss"``
        (``A``, ``B``, ``C``, ``D``).
    data : dict
        The form's coefficients, as checked numbers.
    dt : float or None
        Sample time [s] of a discrete model; ``None`` for a continuous one.

    Examples
    --------
    >>> from liftedilc.scenario.schema import SystemSpec
    >>> SystemSpec("tf", {"num": [1.0], "den": [1.0, -0.5]}, dt=0.01).form
    'tf'
    """

    form: str
    data: dict
    _: KW_ONLY
    dt: float | None = None


@dataclass(frozen=True)
class GenericScenario:
    """A parsed generic scenario (values checked, files not yet read).

    Attributes mirror the tables of the file; ``base`` is the folder that relative paths
    are resolved against; ``source`` names the file in messages. Made by
    :func:`parse_generic` / :func:`load_generic`, not by hand.

    Parameters
    ----------
    name : str
        Label in the report.
    N : int
        Samples per trial.
    dt : float
        Sample time [s].
    trials : int
        Learning trials simulated.
    plant : SystemSpec or None
        The plant model (``None`` when an impulse response is given).
    impulse, frf : Path or None
        Measured impulse response / FRF file (CSV).
    shift : int or None
        Samples of delay removed from the plant (``[plant] shift``).
    units : tuple of str
        ``(input_unit, output_unit)``.
    loop : SystemSpec or None
        Inner feedback controller.
    law, uncertainty, reference, synthesis : dict
        The checked ``[law]``, ``[uncertainty]``, ``[reference]``, ``[synthesis]`` tables.
    u_max : float or None
        ``[limits] u_max``, input unit.
    sigma : float
        Output noise rms, output unit.
    tolerance : float
        ``[learn] tolerance``, output unit.
    source : str
        The file name used in messages.
    base : Path
        Folder relative paths are resolved against.
    raw : dict
        The file's content as read.
    du_max : float or None
        Rate limit of the ILC input, input unit per sample.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01}})
    >>> sc.N, sc.dt, sc.trials, sc.plant.dt
    (50, 0.01, ..., 0.01)
    """

    name: str
    N: int
    _: KW_ONLY
    dt: float
    trials: int
    plant: SystemSpec | None
    impulse: Path | None
    frf: Path | None
    shift: int | None
    units: tuple[str, str]
    loop: SystemSpec | None
    law: dict
    uncertainty: dict
    u_max: float | None
    sigma: float
    reference: dict
    tolerance: float
    source: str
    base: Path
    raw: dict = field(repr=False, default_factory=dict)
    synthesis: dict = field(default_factory=dict)
    #: ``[limits] du_max``: largest ``|u(t) - u(t-1)|`` of the ILC input, input unit per
    #: sample (``None``: no rate limit).
    du_max: float | None = None


def fail(source: str, where: str, value, why: str) -> ScenarioError:
    """The one error of a malformed value: file, key, value and what is wrong.

    Parameters
    ----------
    source : str
        The file name.
    where : str
        The key (``"[trial] N"``).
    value : object
        The value found.
    why : str
        What is wrong with it.

    Returns
    -------
    ScenarioError
        The error, to be raised by the caller (``raise fail(...)``).

    Examples
    --------
    >>> from liftedilc.scenario.schema import fail
    >>> str(fail("my.toml", "[trial] N", -5, "must be > 0"))
    'my.toml: [trial] N = -5: must be > 0'
    """
    return ScenarioError(f"{source}: {where} = {value!r}: {why}")


def number(value, where: str, source: str, *, integer: bool = False,
           positive: bool = True, allow_zero: bool = False) -> float | int:
    """A finite real number (optionally an integer, positive or non-negative).

    Parameters
    ----------
    value : object
        The value read from the file.
    where, source : str
        The key and the file, for the message.
    integer : bool
        Require an integer value (``50`` or ``50.0``).
    positive : bool
        Require ``value > 0`` (``>= 0`` with ``allow_zero``).
    allow_zero : bool
        Accept zero when ``positive``.

    Returns
    -------
    float or int
        ``value`` as a float, or an int when ``integer``.

    Raises
    ------
    ScenarioError
        For a non-number (booleans included), a non-finite number, a non-integer when
        ``integer``, or a sign that is refused.

    Examples
    --------
    >>> from liftedilc.scenario.schema import number
    >>> number(50.0, "[trial] N", "my.toml", integer=True)
    50
    >>> number(0, "[noise] sigma", "my.toml")
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: my.toml: [noise] sigma = 0: must be > 0
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(source, where, value, "must be a number")
    if not math.isfinite(value):
        raise fail(source, where, value, "must be finite")
    if integer and not float(value).is_integer():
        raise fail(source, where, value, "must be an integer")
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        raise fail(source, where, value, "must be >= 0" if allow_zero else "must be > 0")
    return int(value) if integer else float(value)


def number_list(value, where: str, source: str, *, allow_empty: bool = False,
                complex_ok: bool = False) -> list:
    """A list of finite numbers (``complex_ok``: ``[re, im]`` pairs allowed for roots)."""
    if not isinstance(value, list) or (not value and not allow_empty):
        raise fail(source, where, value, "must be a " + ("" if allow_empty else "non-empty ")
                   + "list of numbers")
    out = []
    for v in value:
        if complex_ok and isinstance(v, list) and len(v) == 2:
            re_, im = (number(x, where, source, positive=False) for x in v)
            out.append(complex(re_, im))
        else:
            out.append(number(v, where, source, positive=False))
    return out


def matrix(value, where: str, source: str) -> list[list[float]]:
    """A rectangular list of lists of finite numbers (an empty ``[]`` is a 0 x 0 matrix)."""
    if not isinstance(value, list):
        raise fail(source, where, value, "must be a list of rows")
    rows = [number_list(r, where, source, allow_empty=True) if isinstance(r, list)
            else [number(r, where, source, positive=False)] for r in value]
    if len({len(r) for r in rows}) > 1:
        raise fail(source, where, value, "rows must have the same length")
    return rows


def _check_proper(num: list, den: list, table: str, source: str) -> None:
    """A tf whose numerator degree exceeds the denominator's has no state-space form."""
    def degree(c):
        nz = [i for i, x in enumerate(c) if x != 0]
        return len(c) - 1 - nz[0] if nz else -1

    if degree(num) > degree(den):
        raise ScenarioError(f"{source}: [{table}] num = {num!r} has degree {degree(num)} > "
                            f"{degree(den)} of den = {den!r}: the transfer function is not "
                            "proper (more zeros than poles); add poles (e.g. a roll-off) or "
                            "lower the numerator degree")


def system_spec(t: dict, table: str, source: str, *, required: bool) -> SystemSpec | None:
    """The ``tf`` / ``zpk`` / ``ss`` model in a table (exactly one form)."""
    forms = {"tf": ("num", "den"), "zpk": ("zeros", "poles", "gain"),
             "ss": ("A", "B", "C", "D")}
    given = [f for f, keys in forms.items() if any(k in t for k in keys)]
    if len(given) > 1:
        raise ScenarioError(f"{source}: [{table}] mixes the forms {' and '.join(given)}; give "
                            "num/den (tf), zeros/poles/gain (zpk) or A/B/C/D (ss)")
    if not given:
        if required:
            raise ScenarioError(f"{source}: [{table}] needs a model: num/den (tf), "
                                "zeros/poles/gain (zpk), A/B/C/D (ss) or impulse = 'file.csv'")
        return None
    form = given[0]
    missing = [k for k in forms[form] if k not in t and not (form == "ss" and k == "D")]
    if missing:
        raise ScenarioError(f"{source}: [{table}] {form} model is missing "
                            + ", ".join(missing))
    if form == "tf" and _nested(t["num"]):
        data = _tf_channels(t, table, source)
    elif form == "tf":
        data = {"num": number_list(t["num"], f"[{table}] num", source),
                "den": number_list(t["den"], f"[{table}] den", source)}
        if all(c == 0 for c in data["den"]):
            raise fail(source, f"[{table}] den", t["den"], "must not be all zero")
        _check_proper(data["num"], data["den"], table, source)
    elif form == "zpk":
        data = {"zeros": number_list(t["zeros"], f"[{table}] zeros", source, allow_empty=True,
                                     complex_ok=True),
                "poles": number_list(t["poles"], f"[{table}] poles", source, complex_ok=True),
                "gain": number(t["gain"], f"[{table}] gain", source, positive=False)}
    else:
        data = {k: matrix(t[k], f"[{table}] {k}", source) for k in ("A", "B", "C")}
        # D defaults to the zero matrix of the shape C and B imply (p x m; 1 x 1 for SISO).
        p = max(len(data["C"]), 1)
        m = max(len(data["B"][0]) if data["B"] else 1, 1)
        data["D"] = matrix(t.get("D", [[0.0] * m for _ in range(p)]), f"[{table}] D", source)
    dt = None if "dt" not in t else number(t["dt"], f"[{table}] dt", source)
    return SystemSpec(form=form, data=data, dt=dt)


def _nested(value) -> bool:
    """A MIMO ``tf``: ``num`` is a p x m nested list (``num[i][j]`` a coefficient list)."""
    return isinstance(value, list) and bool(value) and isinstance(value[0], list)


def _tf_channels(t: dict, table: str, source: str) -> dict:
    """A p x m transfer-function matrix in python-control's MIMO form.

    ``num[i][j]`` and ``den[i][j]`` are the coefficient lists of the channel from input
    ``j`` to output ``i`` (descending powers); both nested lists must be p x m.
    """
    out = {}
    for key in ("num", "den"):
        v = t[key]
        if not _nested(v) or not all(isinstance(r, list) and r and all(
                isinstance(c, list) for c in r) for r in v):
            raise fail(source, f"[{table}] {key}", v, "a MIMO tf needs num and den both as "
                       "p x m nested lists of coefficient lists (num[i][j]: input j -> "
                       "output i)")
        out[key] = [[number_list(c, f"[{table}] {key}[{i}][{j}]", source)
                     for j, c in enumerate(r)] for i, r in enumerate(v)]
    shape = [(len(out[k]), {len(r) for r in out[k]}) for k in ("num", "den")]
    if any(len(cols) != 1 for _, cols in shape) or shape[0] != shape[1]:
        raise fail(source, f"[{table}] num/den", (t["num"], t["den"]),
                   "num and den must be p x m nested lists of the same shape, got "
                   + " and ".join(f"{n} rows of {sorted(c)} columns" for n, c in shape))
    for i, r in enumerate(out["den"]):
        for j, c in enumerate(r):
            if all(x == 0 for x in c):
                raise fail(source, f"[{table}] den[{i}][{j}]", c, "must not be all zero")
    return out


def _gain(value, where: str, source: str, **kw):
    """A number, or a matrix (list of rows) of numbers: a MIMO gain or weight."""
    if isinstance(value, list):
        rows = matrix(value, where, source)
        if not rows or not rows[0]:
            raise fail(source, where, value, "must be a non-empty matrix (list of rows)")
        return rows
    return number(value, where, source, **kw)


def _check_tables(data: dict, source: str) -> dict[str, dict]:
    for key in data:
        if key not in _TOP and key not in _TABLES:
            raise ScenarioError(f"{source}: unknown key {key!r}; valid: "
                                + ", ".join(sorted(_TOP | set(_TABLES))))
    tables = {}
    for tname, allowed in _TABLES.items():
        t = data.get(tname, {})
        if not isinstance(t, dict):
            raise fail(source, f"[{tname}]", t, "must be a table")
        for key in t:
            if key not in allowed:
                raise ScenarioError(f"{source}: unknown key {key!r} in [{tname}]; valid: "
                                    + ", ".join(sorted(allowed)))
        tables[tname] = t
    return tables


def _path(value, where: str, source: str, base: Path) -> Path:
    if not isinstance(value, str) or not value:
        raise fail(source, where, value, "must be a file name (a string)")
    return (base / value) if not Path(value).is_absolute() else Path(value)


def _law(t: dict, source: str) -> dict:
    kind = t.get("type", "p")
    if kind not in LAW_TYPES:
        raise fail(source, "[law] type", kind, "must be one of " + ", ".join(LAW_TYPES))
    allowed = {"p": {"kp", "lead"}, "pd": {"kp", "kd", "lead"},
               "current-iteration": {"P", "Q"}, "q-filtered": {"taps", "lead", "q_cutoff",
                                                                "q_order", "zero_phase",
                                                                "q_notches"},
               "norm-optimal": {"we", "wdu", "wu"}, "fir": {"taps", "lead", "window"}}[kind]
    extra = sorted(set(t) - allowed - {"type"})
    if extra:
        raise ScenarioError(f"{source}: [law] type = {kind!r} takes " + ", ".join(sorted(allowed))
                            + f"; got also {', '.join(extra)}")
    law: dict = {"type": kind}
    for k in ("kp", "kd", "P", "Q", "we", "wdu", "wu"):
        if k in t:
            # A matrix is an m x p gain (or a weight matrix) of a MIMO plant.
            law[k] = _gain(t[k], f"[law] {k}", source, positive=k in ("we", "wdu", "wu"),
                           allow_zero=k in ("wdu", "wu"))
    if "lead" in t:
        law["lead"] = number(t["lead"], "[law] lead", source, integer=True, allow_zero=True)
    if "taps" in t:
        # A list of matrices (lists of rows): the m x p matrix taps of a MIMO FIR law.
        law["taps"] = ([matrix(x, f"[law] taps[{j}]", source) for j, x in enumerate(t["taps"])]
                       if _nested(t["taps"]) else number_list(t["taps"], "[law] taps", source))
    if "q_cutoff" in t:
        law["q_cutoff"] = number(t["q_cutoff"], "[law] q_cutoff", source)
    if "q_order" in t:
        law["q_order"] = number(t["q_order"], "[law] q_order", source, integer=True)
    if "q_notches" in t:
        law["q_notches"] = _bands(t["q_notches"], "[law] q_notches", source,
                                  "[[frequency, width], ...] in Hz")
    if "zero_phase" in t:
        if not isinstance(t["zero_phase"], bool):
            raise fail(source, "[law] zero_phase", t["zero_phase"], "must be true or false")
        law["zero_phase"] = t["zero_phase"]
    if "window" in t:
        if t["window"] not in ("pre-actuated", "truncated"):
            raise fail(source, "[law] window", t["window"],
                       "must be 'pre-actuated' or 'truncated'")
        law["window"] = t["window"]
    need = {"p": ["kp"], "pd": ["kp", "kd"], "current-iteration": ["Q"],
            "q-filtered": ["taps", "q_cutoff"], "norm-optimal": [], "fir": ["taps"]}[kind]
    missing = [k for k in need if k not in law]
    if missing:
        raise ScenarioError(f"{source}: [law] type = {kind!r} needs " + ", ".join(missing))
    return law


def _uncertainty(t: dict, source: str, plant: SystemSpec | None = None,
                 dt: float | None = None) -> dict:
    out: dict = {}
    box = box_spec(t, plant, source)       # [uncertainty] box, box_cells
    if box is not None:
        out["box"] = box
    mode = mode_spec(t, plant, source, dt=dt)     # [uncertainty] mode (needs [trial] dt)
    if mode is not None:
        out["mode"] = mode
    if "delay" in t:
        out["delay"] = number(t["delay"], "[uncertainty] delay", source, integer=True,
                              allow_zero=True)
    if "frf_radius" in t:
        out["frf_radius"] = number(t["frf_radius"], "[uncertainty] frf_radius", source,
                                   allow_zero=True)
    if "weight" in t:
        w = t["weight"]
        if not isinstance(w, dict):
            raise fail(source, "[uncertainty] weight", w, "must be a table {num, den[, dt]}")
        out["weight"] = system_spec(w, "uncertainty.weight", source, required=True)
    if "sensor_gain" in t:
        g = t["sensor_gain"]
        lo_hi = number_list(g, "[uncertainty] sensor_gain", source)
        if len(lo_hi) != 2 or not 0 < lo_hi[0] <= lo_hi[1]:
            raise fail(source, "[uncertainty] sensor_gain", g,
                       "must be [low, high] with 0 < low <= high")
        out["sensor_gain"] = (float(lo_hi[0]), float(lo_hi[1]))
    if "sensor_cells" in t:
        out["sensor_cells"] = number(t["sensor_cells"], "[uncertainty] sensor_cells", source,
                                     integer=True)
    if "members" in t:
        m = t["members"]
        if not isinstance(m, list) or not m or not all(isinstance(x, dict) for x in m):
            raise fail(source, "[uncertainty] members", m,
                       "must be a non-empty list of model tables {num, den} / {zeros, ...}")
        out["members"] = [system_spec(x, f"uncertainty.members[{i}]", source, required=True)
                          for i, x in enumerate(m)]
    return out


def _bands(value, where: str, source: str, form: str, nyquist: float | None = None
           ) -> list[list[float]]:
    """A list of positive number pairs (notch bands ``[lo, hi]``, notches ``[f, width]``)."""
    if not isinstance(value, list) or not all(isinstance(b, list) for b in value):
        raise fail(source, where, value, f"must be a list {form}")
    out = [number_list(b, where, source) for b in value]
    if any(len(b) != 2 or b[0] <= 0 or b[1] <= 0 for b in out):
        raise fail(source, where, value, f"must be a list {form} of positive pairs")
    if nyquist is not None and any(not b[0] < b[1] < nyquist for b in out):
        raise fail(source, where, value, f"every band needs lo < hi < {nyquist:g} Hz (Nyquist)")
    return out


def _synthesis(t: dict, source: str, dt: float) -> dict:
    """The ``[synthesis]`` table, as given (defaults depend on the model: ``synthesize.py``)."""
    out: dict = {}
    nyquist = 0.5 / dt
    for key in ("causal_taps", "lead", "q_order"):
        if key in t:
            out[key] = number(t[key], f"[synthesis] {key}", source, integer=True,
                              allow_zero=key == "lead")
    if "max_gain" in t:
        out["max_gain"] = number(t["max_gain"], "[synthesis] max_gain", source)
    if "q_cutoffs_hz" in t:
        fcs = number_list(t["q_cutoffs_hz"], "[synthesis] q_cutoffs_hz", source)
        if not all(0 < f < nyquist for f in fcs):
            raise fail(source, "[synthesis] q_cutoffs_hz", t["q_cutoffs_hz"],
                       f"every cutoff must lie in (0, {nyquist:g}) Hz (Nyquist)")
        out["q_cutoffs_hz"] = fcs
    if "band_hz" in t:
        band = number_list(t["band_hz"], "[synthesis] band_hz", source)
        if len(band) != 2 or not 0 < band[0] < band[1] < nyquist:
            raise fail(source, "[synthesis] band_hz", t["band_hz"],
                       f"must be [lo, hi] with 0 < lo < hi < {nyquist:g} Hz (Nyquist)")
        out["band_hz"] = band
    if "notch_bands_hz" in t:
        out["notch_bands_hz"] = _bands(t["notch_bands_hz"], "[synthesis] notch_bands_hz",
                                       source, "[[lo, hi], ...] in Hz", nyquist)
    if "notch_depth" in t:
        depth = number(t["notch_depth"], "[synthesis] notch_depth", source)
        if not depth < 1:
            raise fail(source, "[synthesis] notch_depth", depth, "must lie in (0, 1)")
        out["notch_depth"] = depth
    if "auto_notch" in t:
        if not isinstance(t["auto_notch"], bool):
            raise fail(source, "[synthesis] auto_notch", t["auto_notch"],
                       "must be true or false")
        out["auto_notch"] = t["auto_notch"]
    return out


def _reference(t: dict, source: str, base: Path) -> dict:
    kind = t.get("type", "step")
    if kind not in REFERENCE_TYPES:
        raise fail(source, "[reference] type", kind,
                   "must be one of " + ", ".join(REFERENCE_TYPES))
    ref: dict = {"type": kind}
    if kind == "csv":
        if "file" not in t:
            raise ScenarioError(f"{source}: [reference] type = 'csv' needs file")
        ref["file"] = _path(t["file"], "[reference] file", source, base)
        return ref
    # A list gives one value per output channel (a MIMO plant); a number is every channel's.
    ref["amplitude"] = _per_channel(t.get("amplitude", 1.0), "[reference] amplitude", source,
                                    positive=False)
    if kind == "harmonic":
        if "frequency" not in t:
            raise ScenarioError(f"{source}: [reference] type = 'harmonic' needs frequency "
                                "[Hz]")
        ref["frequency"] = _per_channel(t["frequency"], "[reference] frequency", source)
    else:
        ref["start"] = _per_channel(t.get("start", 0.0), "[reference] start", source,
                                    allow_zero=True)
    return ref


def _per_channel(value, where: str, source: str, **kw):
    """A number, or a non-empty list of numbers (one per output channel)."""
    if isinstance(value, list):
        if not value:
            raise fail(source, where, value, "must be a number or a non-empty list")
        return [number(v, where, source, **kw) for v in value]
    return number(value, where, source, **kw)


def _units(t: dict, source: str) -> tuple[str, str]:
    out = []
    for key, default in (("input_unit", "1"), ("output_unit", "1")):
        u = t.get(key, default)
        if not isinstance(u, str) or not u.strip():
            raise fail(source, f"[plant] {key}", u, "must be a non-empty string")
        out.append(u.strip())
    return out[0], out[1]


def parse_generic(data: dict, *, source: str = "<dict>", base: str | os.PathLike = ".",
                  ) -> GenericScenario:
    """Check a generic scenario (the TOML content as a dict).

    Parameters
    ----------
    data : dict
        The content of the file (:func:`read_toml`).
    source : str
        The file name used in messages.
    base : path
        Folder that relative paths (impulse, FRF, reference files) are resolved against.

    Returns
    -------
    GenericScenario
        The checked values (files are not read yet).

    Raises
    ------
    ScenarioError
        Naming the file, the key and the value that are wrong.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, 1.0]},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01}})
    >>> sc.plant.form, sc.N, sc.law
    ('tf', 50, {'type': 'p', 'kp': 0.5})
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a TOML table, got {type(data)}")
    base = Path(base)
    tables = _check_tables(data, source)
    schema = data.get("schema", SCHEMA_VERSION)
    if schema != SCHEMA_VERSION:
        raise fail(source, "schema", schema, f"this version reads schema = {SCHEMA_VERSION}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise fail(source, "name", name, "must be a non-empty string")
    p, tr = tables["plant"], tables["trial"]
    for key in ("N", "dt"):
        if key not in tr:
            raise ScenarioError(f"{source}: [trial] {key} is required")
    impulse = _path(p["impulse"], "[plant] impulse", source, base) if "impulse" in p else None
    plant = system_spec(p, "plant", source, required=impulse is None)
    if plant is not None and impulse is not None:
        raise ScenarioError(f"{source}: [plant] has both a model and impulse = "
                            f"{p['impulse']!r}; give one")
    if impulse is not None and "dt" in p:
        raise ScenarioError(f"{source}: [plant] dt: an impulse response takes its sample time "
                            "from its time column")
    noreset_options(data, source)           # [trial] reset, [disturbance]
    loop = system_spec(tables["loop"], "loop", source, required=False)
    if tables["loop"] and loop is None:
        raise ScenarioError(f"{source}: [loop] needs a controller model (num/den, "
                            "zeros/poles/gain or A/B/C/D); omit the table for no loop")
    return GenericScenario(
        name=name,
        N=number(tr["N"], "[trial] N", source, integer=True),
        dt=number(tr["dt"], "[trial] dt", source),
        trials=number(tr.get("trials", 30), "[trial] trials", source, integer=True),
        plant=plant, impulse=impulse,
        frf=_path(p["frf"], "[plant] frf", source, base) if "frf" in p else None,
        shift=(None if "shift" not in p else number(p["shift"], "[plant] shift", source,
                                                     integer=True, allow_zero=True)),
        units=_units(p, source), loop=loop, law=_law(tables["law"], source),
        uncertainty=_uncertainty(tables["uncertainty"], source, plant,
                                 number(tr["dt"], "[trial] dt", source)),
        u_max=(None if "u_max" not in tables["limits"]
               else number(tables["limits"]["u_max"], "[limits] u_max", source)),
        du_max=(None if "du_max" not in tables["limits"]
                else number(tables["limits"]["du_max"], "[limits] du_max", source)),
        sigma=number(tables["noise"].get("sigma", 0.0), "[noise] sigma", source,
                     allow_zero=True),
        reference=_reference(tables["reference"], source, base),
        tolerance=number(tables["learn"].get("tolerance", 0.05), "[learn] tolerance", source,
                         allow_zero=True),
        source=source, base=base, raw=data,
        synthesis=_synthesis(tables["synthesis"], source,
                             number(tr["dt"], "[trial] dt", source)))


def read_toml(path: str | os.PathLike) -> dict:
    """The content of a TOML file; :class:`ScenarioError` when it cannot be read.

    Parameters
    ----------
    path : path
        The TOML file.

    Returns
    -------
    dict
        Its content.

    Raises
    ------
    ScenarioError
        When the file does not exist, cannot be read, or is not valid TOML.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.schema import read_toml
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = path.write_text("[trial]\\nN = 50\\n")
    >>> read_toml(path)
    {'trial': {'N': 50}}
    >>> _ = path.write_text("[trial\\n")
    >>> read_toml(path)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: scenario file ... is not valid TOML: ...
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise ScenarioError(f"scenario file {path} does not exist") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario file {path} cannot be read: {exc}") from exc
    key = (str(path.resolve()), text)
    if key not in _PARSED:
        try:
            content = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"scenario file {path} is not valid TOML: {exc}") from exc
        _PARSED.clear()        # one file per command: keep only the latest
        _PARSED[key] = content
    # A copy: the parsers may normalize tables in place.
    return copy.deepcopy(_PARSED[key])


#: The last file :func:`read_toml` parsed, keyed by its path and text: a command's
#: dispatch (:func:`scenario_kind`) and its loader parse it once, and an edit in between
#: (a different text) is parsed afresh, never served stale.
_PARSED: dict = {}


def scenario_kind(path: str | os.PathLike) -> str:
    """``"generic"`` or ``"bearing"``: the one place a command decides which loader to use.

    Parameters
    ----------
    path : path
        The scenario file.

    Returns
    -------
    str
        ``"bearing"`` for a file naming a ``preset`` (the AMB application,
        :mod:`liftedilc.apps.amb.scenariofile`), ``"generic"`` otherwise
        (:func:`load_generic`). The parsed content is kept, so the loader that follows does
        not parse the file again.

    Raises
    ------
    ScenarioError
        When the file cannot be read or is not valid TOML.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.schema import scenario_kind
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = path.write_text('preset = "tang2019-physical"\\n')
    >>> scenario_kind(path)
    'bearing'
    """
    return "generic" if is_generic(read_toml(path)) else "bearing"


def is_generic(data: dict) -> bool:
    """True for a generic scenario (no ``preset``: the bearing's files name one).

    Parameters
    ----------
    data : dict
        The content of a scenario file.

    Returns
    -------
    bool
        Whether it is a generic scenario (a dict without ``preset``).

    Examples
    --------
    >>> from liftedilc.scenario.schema import is_generic
    >>> is_generic({"plant": {}}), is_generic({"preset": "tang2019-physical"})
    (True, False)
    """
    return isinstance(data, dict) and "preset" not in data


def load_generic(path: str | os.PathLike) -> GenericScenario:
    """Read and check a generic scenario file (paths relative to its folder).

    Parameters
    ----------
    path : path
        The TOML file.

    Returns
    -------
    GenericScenario
        The checked scenario (:func:`parse_generic`).

    Raises
    ------
    ScenarioError
        When the file cannot be read or a value is malformed (naming the key).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.schema import load_generic
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "lag.toml"
    >>> _ = path.write_text('''
    ... [plant]
    ... num = [1.0]
    ... den = [1.0, -0.5]
    ... dt = 0.01
    ... [law]
    ... type = "p"
    ... kp = 0.5
    ... [trial]
    ... N = 50
    ... dt = 0.01
    ... ''')
    >>> sc = load_generic(path)
    >>> sc.name, sc.N, sc.base == path.parent.resolve()
    ('lag', 50, True)
    """
    path = Path(path)
    return parse_generic(read_toml(path), source=str(path), base=path.resolve().parent)


__all__ = ["SCHEMA_VERSION", "LAW_TYPES", "REFERENCE_TYPES", "SystemSpec", "GenericScenario",
           "parse_generic", "load_generic", "read_toml", "scenario_kind", "is_generic", "number",
           "fail"]
