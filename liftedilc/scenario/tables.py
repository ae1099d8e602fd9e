"""The scenario in a report: one table, a row per key, with its unit (not a JSON dump).

Long lists (FIR taps, matrices) are summarized (count, first values, largest magnitude);
numbers are rounded to 6 significant digits without crossing 1
(:func:`liftedilc.reporting.html.rounded`). The files keep every digit.
"""

from __future__ import annotations

import numpy as np

from liftedilc.reporting.html import Report, rounded

#: Lists longer than this are summarized.
MAX_LISTED = 6


def _units(raw: dict, units: tuple[str, str]) -> dict[tuple[str, str], str]:
    """The unit of each ``(table, key)``; ``u``/``y`` the input and output units."""
    u, y = units
    g, inv = f"{y}/{u}", f"{u}/{y}"
    cont = "dt" not in (raw.get("plant") or {})
    root = "1/s as [re, im]" if cont else "z-plane, [re, im]"
    return {("plant", "gain"): g, ("plant", "zeros"): root, ("plant", "poles"): root,
            ("plant", "num"): "coefficients", ("plant", "den"): "coefficients",
            ("plant", "dt"): "s", ("plant", "frf"): "file", ("plant", "impulse"): "file",
            ("loop", "dt"): "s",
            ("law", "kp"): inv, ("law", "kd"): f"{u} s/{y}", ("law", "taps"): inv,
            ("law", "lead"): "samples", ("law", "q_cutoff"): "Hz", ("law", "q_order"): "",
            ("reference", "amplitude"): y, ("reference", "frequency"): "Hz",
            ("reference", "file"): "file", ("trial", "N"): "samples", ("trial", "dt"): "s",
            ("trial", "trials"): "trials", ("noise", "sigma"): y, ("limits", "u_max"): u,
            ("limits", "du_max"): f"{u}/sample", ("learn", "tolerance"): "relative",
            ("uncertainty", "delay"): "samples", ("uncertainty", "frf_radius"): g,
            ("synthesis", "causal_taps"): "taps", ("synthesis", "lead"): "samples",
            ("synthesis", "q_cutoffs_hz"): "Hz", ("synthesis", "band_hz"): "Hz",
            ("synthesis", "q_order"): "", ("synthesis", "max_gain"): inv,
            ("synthesis", "notch_bands_hz"): "Hz", ("synthesis", "notch_depth"): "",
            ("law", "q_notches"): "Hz"}


def _value(v) -> str:
    if isinstance(v, bool) or v is None:
        return str(v).lower()
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return rounded(v)
    if isinstance(v, str):
        return v
    if isinstance(v, dict):
        return "; ".join(f"{k} = {_value(x)}" for k, x in v.items())
    flat = list(np.asarray(v, dtype=object).ravel()) if isinstance(v, list) else []
    if flat and all(isinstance(x, int | float) and not isinstance(x, bool) for x in flat):
        arr = np.asarray(v, dtype=float)
        shape = "x".join(map(str, arr.shape))
        if arr.size <= MAX_LISTED:
            text = ", ".join(_value(x) for x in flat)
            return f"[{text}]" if arr.ndim == 1 else f"{shape}: {text}"
        first = ", ".join(_value(x) for x in flat[:3])
        return (f"{arr.size} values ({shape}): {first}, ... (largest |value| "
                f"{rounded(float(np.max(np.abs(arr))))})")
    return str(v)


def scenario_rows(raw: dict, units: tuple[str, str]) -> list[list[str]]:
    """``[table, key, value, unit]`` for every key of the scenario's tables.

    Parameters
    ----------
    raw : dict
        The scenario's TOML content.
    units : tuple of str
        ``(input_unit, output_unit)``: the units of gains, amplitudes and limits follow.

    Returns
    -------
    list of list of str
        One row per key, in file order; top-level keys have an empty table name.

    Examples
    --------
    >>> from liftedilc.scenario.tables import scenario_rows
    >>> rows = scenario_rows({"trial": {"N": 500, "dt": 0.001},
    ...                       "law": {"type": "p", "kp": 0.99999996}}, ("N", "m"))
    >>> rows[0], rows[2]
    (['[trial]', 'N', '500', 'samples'], ['[law]', 'type', 'p', ''])
    >>> rows[3]
    ['[law]', 'kp', '0.99999996', 'N/m']
    """
    unit = _units(raw, units)
    rows = []
    for table, body in raw.items():
        if not isinstance(body, dict):
            rows.append(["", table, _value(body), ""])
            continue
        for key, v in body.items():
            rows.append([f"[{table}]", key, _value(v), unit.get((table, key), "")])
    return rows


def add_scenario_table(rep: Report, raw: dict, units: tuple[str, str],
                       settings: dict | None = None) -> None:
    """The scenario (and the synthesis settings used) as tables in ``rep``.

    Parameters
    ----------
    rep : Report
        The report to add to.
    raw : dict
        The scenario's TOML content.
    units : tuple of str
        ``(input_unit, output_unit)``.
    settings : dict, optional
        The synthesis settings used (defaults filled in): a second table.

    Examples
    --------
    >>> from liftedilc.reporting.html import Report
    >>> from liftedilc.scenario.tables import add_scenario_table
    >>> rep = Report("demo")
    >>> add_scenario_table(rep, {"trial": {"N": 500, "dt": 0.001}}, ("V", "m"),
    ...                    settings={"causal_taps": 40})
    >>> rep.to_html().count("<table>")
    2
    """
    rep.heading("Scenario")
    rep.table(["table", "key", "value", "unit"], scenario_rows(raw, units))
    if settings:
        rep.heading("Synthesis settings used (defaults filled in)")
        rep.table(["table", "key", "value", "unit"],
                  scenario_rows({"synthesis": {k: v for k, v in settings.items()
                                               if k != "notes"}}, units))


__all__ = ["MAX_LISTED", "scenario_rows", "add_scenario_table"]
