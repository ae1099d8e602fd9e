"""``liftedilc status RUN``: a run's history against the certified bound, table and page.

Read-only on the history (the run folder's consistency is checked as ``learn`` checks it,
nothing is rolled forward): one line per trial -- ``||e_k||_2``, the certified quantity
(``||e_k||`` for an incremental law, ``||u_k+1 - u_k||`` for a Q-filtered one), the
prediction ``||T||_2 x previous`` and the alarm level, the alarm and whether the next input
was withheld -- and ``RUN/status.html`` with the plot of both against the certified
``||T||_2^k`` envelope (the only file ``status`` writes, replaced atomically each time).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from liftedilc.reporting import plots
from liftedilc.reporting.html import Report
from liftedilc.scenario.trials import (
    by_run_policy,
    declares_noreset,
    open_run,
    replace_atomically,
)


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def status_rows(state) -> list[list[str]]:
    """One row per trial: k, ||e_k||, the certified quantity, bound, alarm level, flags.

    Parameters
    ----------
    state : RunState
        The run (:func:`~liftedilc.scenario.trials.open_run`).

    Returns
    -------
    list of list of str
        Numbers to 4 significant digits, ``-`` where there is no prediction (trial 0).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "lag.toml").write_text('''
    ... [plant]
    ... num = [1.0]
    ... den = [1.0, -0.5]
    ... dt = 0.01
    ... [law]
    ... type = "p"
    ... kp = 0.5
    ... [trial]
    ... N = 5
    ... dt = 0.01
    ... ''')
    >>> from liftedilc.scenario.data import write_signal
    >>> from liftedilc.scenario.trials import init_run, learn, open_run
    >>> _ = init_run(d / "lag.toml", d / "run")
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> _ = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.status import status_rows
    >>> status_rows(open_run(d / "run", repair=False))
    [['0', '2.236', '2.236', '-', '-', 'ok']]
    """
    rows = []
    for t in state.trials:
        p = t["prediction"]
        flags = ("ALARM" if t["alarm"] else "ok") + (", input withheld" if t.get("withheld")
                                                     else "")
        rows.append([str(t["k"]), _fmt(t["e_norm"]), _fmt(p["measured"]), _fmt(p["bound"]),
                     _fmt(p["allowed"]), flags + (", clipped" if t.get("clipped") else "")])
    return rows


def _certified(run: dict) -> str:
    """What is certified for the run's declared model, in words."""
    reset = (f"certified ||T||_2 <= {run['upper']:.6g} ({run['verdict']}, {run['space']} "
             "space)")
    if not declares_noreset(run):
        return reset
    nr = run.get("noreset") or {}
    proof = "" if "verdict" in nr else " (not recorded by this run's init)"
    if "verdict" in nr:
        proof = (f": {nr['verdict']}, rho(M) >= {nr['rho_lower']:.6g}"
                 if nr.get("rho_lower") is not None
                 else f": {nr['verdict']}, ||M||_W <= {nr['bound']:.6g} (weighted norm of the "
                      "carried state and the signal)")
    return (f"no reset model{proof}; no per-trial prediction (the carried state is not "
            f"measured); reset map for comparison {reset}")


def status_text(state) -> str:
    """The table ``status`` prints.

    Parameters
    ----------
    state : RunState
        The run.

    Returns
    -------
    str
        A heading (name, N, trials, the certified bound) and one line per trial.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "lag.toml").write_text('''
    ... [plant]
    ... num = [1.0]
    ... den = [1.0, -0.5]
    ... dt = 0.01
    ... [law]
    ... type = "p"
    ... kp = 0.5
    ... [trial]
    ... N = 5
    ... dt = 0.01
    ... ''')
    >>> from liftedilc.scenario.data import write_signal
    >>> from liftedilc.scenario.trials import init_run, learn, open_run
    >>> _ = init_run(d / "lag.toml", d / "run")
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> _ = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.status import status_text
    >>> print(status_text(open_run(d / "run", repair=False)))
    run ...: lag, N = 5, 1 trial(s) recorded; certified ||T||_2 <= 0.663057 (monotonic, ...)
      k  ||e_k||_2 [1]  ||e_k||_2 [1]  predicted <=  alarm above  status
      0          2.236          2.236             -            -      ok
    """
    run = state.run
    what = state.trials[0]["prediction"]["quantity"] if state.trials else (
        "||e_k||_2" if run["space"] == "error" else "||u_k+1 - u_k||_2")
    unit = run["output_unit"] if run["space"] == "error" else run["input_unit"]
    head = [f"run {state.folder}: {run['name']}, N = {run['N']}, {len(state.trials)} trial(s)"
            f" recorded; {_certified(run)}"]
    if not state.trials:
        return head[0] + "\n  no trial recorded yet: liftedilc learn RUN --error e_0.csv"
    cols = ["k", f"||e_k||_2 [{run['output_unit']}]", f"{what} [{unit}]",
            "predicted <=", "alarm above", "status"]
    table = [cols, *status_rows(state)]
    widths = [max(len(r[i]) for r in table) for i in range(len(cols))]
    lines = ["  " + "  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True))
             for r in table]
    return "\n".join(head + lines)


def status_page(state) -> Report:
    """The HTML page: the table and the plot of the history against the certified bound.

    Parameters
    ----------
    state : RunState
        The run.

    Returns
    -------
    Report
        The page (not written: :func:`run_status` writes it).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "lag.toml").write_text('''
    ... [plant]
    ... num = [1.0]
    ... den = [1.0, -0.5]
    ... dt = 0.01
    ... [law]
    ... type = "p"
    ... kp = 0.5
    ... [trial]
    ... N = 5
    ... dt = 0.01
    ... ''')
    >>> from liftedilc.scenario.data import write_signal
    >>> from liftedilc.scenario.trials import init_run, learn, open_run
    >>> _ = init_run(d / "lag.toml", d / "run")
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> _ = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.status import status_page
    >>> "MODEL MISMATCH" in status_page(open_run(d / "run", repair=False)).to_html()
    False
    """
    run = state.run
    rep = Report(f"liftedilc run status: {run['name']}")
    rep.text(f"Run folder {state.folder}; N = {run['N']} samples at dt = {run['dt']:g} s; "
             f"{_certified(run)}.")
    if not state.trials:
        rep.text("No trial recorded yet.")
        return rep
    rep.table(["k", f"||e_k||_2 [{run['output_unit']}]", state.trials[0]["prediction"]
               ["quantity"], "predicted <=", "alarm above", "status"], status_rows(state))
    q = np.array([t["prediction"]["measured"] for t in state.trials])
    e = np.array([t["e_norm"] for t in state.trials])
    series = {f"||e_k||_2 [{run['output_unit']}]": e}
    what = f"||e_k||_2 [{run['output_unit']}]"
    if run["space"] != "error":
        what = f"||u_k+1 - u_k||_2 [{run['input_unit']}]"
        series[what] = q
    k = np.arange(q.size)
    # No reset: nothing proven bounds the measured norms trial by trial (no envelope).
    bounds = None if declares_noreset(run) else {
        f"certified bound of {what.split(' [')[0]}: ||T||^k x first": q[0] * run["upper"] ** k}
    rep.figure("status", plots.plot_error_norms(
        series, bounds=bounds, title=f"{run['name']}: measured history",
        ylabel="norm per trial"),
        "Measured history (no reset: no certified envelope, the carried state is not "
        "measured)." if bounds is None else
        "Measured history against the certified envelope ||T||_2^k times the first value "
        "(the certified quantity; measurement noise not included).")
    alarms = [t["k"] for t in state.trials if t["alarm"]]
    if alarms:
        rep.message(f"MODEL MISMATCH at trial(s) {', '.join(map(str, alarms))}: the machine "
                    "does not behave like the design model.", "alarm")
    return rep


@by_run_policy
def run_status(folder: str | os.PathLike) -> tuple[str, Path, bool]:
    """``(table, status.html path, any alarm)`` of the run folder ``folder``.

    Writes (replaces) ``RUN/status.html``, the only file ``status`` writes.

    Parameters
    ----------
    folder : path
        The run folder.

    Returns
    -------
    table : str
        :func:`status_text`.
    page : Path
        ``RUN/status.html``.
    alarm : bool
        Whether any trial fired the MODEL MISMATCH alarm.

    Raises
    ------
    RunError
        For a folder that is not a run or is inconsistent.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "lag.toml").write_text('''
    ... [plant]
    ... num = [1.0]
    ... den = [1.0, -0.5]
    ... dt = 0.01
    ... [law]
    ... type = "p"
    ... kp = 0.5
    ... [trial]
    ... N = 5
    ... dt = 0.01
    ... ''')
    >>> from liftedilc.scenario.data import write_signal
    >>> from liftedilc.scenario.trials import init_run, learn, open_run
    >>> _ = init_run(d / "lag.toml", d / "run")
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> _ = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.status import run_status
    >>> table, page, alarm = run_status(d / "run")
    >>> page.name, alarm
    ('status.html', False)
    """
    state = open_run(folder, repair=False)
    page = Path(folder) / "status.html"
    replace_atomically(page, status_page(state).to_html().encode("utf-8"))
    return status_text(state), page, any(t["alarm"] for t in state.trials)


__all__ = ["status_rows", "status_text", "status_page", "run_status"]
