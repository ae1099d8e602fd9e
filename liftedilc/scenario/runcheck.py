"""``liftedilc verify RUN``: a run folder re-checked, its history recomputed.

A run folder (``liftedilc init``) is verified like a result folder: ``certificate.json``
is recomputed; ``run.json``'s verdict and bound must be the certificate's (and, for a run
made with ``--design``, its ``origin.certificate_sha256``); the folder must pass the
consistency check ``learn`` makes (every trial file hashed in the journal, the law
regenerated from the stored scenario reproducing the fingerprint recorded at init); and
every recorded trial is recomputed: ``u_k+1 = law.update(u_k, e_k)`` projected onto the
run's ``[limits]`` as ``learn`` does, equal to the recorded one (relative
:data:`HISTORY_RTOL`), and ``u_k+1.csv`` holding it (unless it was withheld after an
alarm and not released). A run of a machine that does not reset (``[trial] reset =
false``) records its no-reset verdict (``run.json`` ``noreset``): it is recomputed from the
stored scenario (verdict and model equal, the bound and ``rho_lower`` to
``NORESET_VERIFY_RTOL``, the bound never below the recomputed one).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from liftedilc.errors import LiftedILCError
from liftedilc.scenario.claims import FolderVerification, _verify_certificate_file
from liftedilc.scenario.trials import _input_name, _journal, _limited, by_run_policy, open_run

#: Relative agreement of a recomputed input with the recorded one (the same law on the
#: same data; another BLAS rounds the matvecs differently).
HISTORY_RTOL = 1e-9


@by_run_policy
def verify_run(folder: str | os.PathLike) -> FolderVerification:
    """Verify a run folder (module docs); every problem named.

    Parameters
    ----------
    folder : path
        The run folder (``liftedilc init``).

    Returns
    -------
    FolderVerification
        Truthy when the certificate recomputes, ``run.json`` agrees with it, the folder is
        consistent and every recorded trial recomputes. Problems are reported, never
        raised (a folder that is not a run too).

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
    >>> from liftedilc.scenario.runcheck import verify_run
    >>> res = verify_run(d / "run")
    >>> bool(res), res.checked[-1]
    (True, 'the history (1 trial(s))')

    A folder that is not a run is reported, not raised:

    >>> import tempfile
    >>> from liftedilc.scenario.runcheck import verify_run
    >>> verify_run(tempfile.mkdtemp()).ok
    False
    """
    folder = Path(folder)
    res = FolderVerification(folder)
    try:
        state = open_run(folder, repair=False)
    except (LiftedILCError, OSError) as exc:
        res.problems.append(("run folder", "consistent", " ".join(str(exc).split())))
        return res
    res.checked.append("run.json, journal.json, trials/")
    cpath = folder / "certificate.json"
    if not cpath.exists():
        res.problems.append(("certificate.json", "the run's certificate", "missing"))
    elif _verify_certificate_file(cpath, res) is not None:
        from liftedilc.certification import Certificate

        cert = Certificate.load(cpath)
        run = state.run
        for key, mine in (("verdict", cert.verdict), ("upper", cert.upper)):
            if run[key] != mine:
                res.problems.append((f"run.json: {key}", run[key], mine))
        want = (run.get("origin") or {}).get("certificate_sha256")
        have = cert.to_dict()["certificate_sha256"]
        if want is not None and want != have:
            res.problems.append(("run.json: origin.certificate_sha256", want, have))
    _recompute_noreset(folder, state.run, res)
    _recompute_history(folder, state, res)
    return res


def _recompute_noreset(folder: Path, run: dict, res: FolderVerification) -> None:
    """``run.json``'s ``noreset`` summary against :func:`noreset_summary` of the stored
    scenario (none recorded: nothing to check; runs before the field have none)."""
    stored = run.get("noreset")
    if stored is None:
        return
    from liftedilc.scenario.build import build_model
    from liftedilc.scenario.noreset import _bound_ok
    from liftedilc.scenario.schema import parse_generic
    from liftedilc.scenario.trials import noreset_summary

    try:
        sc = parse_generic(run["scenario_data"], source=str(folder / "run.json"),
                           base=folder / "data")
        mine = noreset_summary(build_model(sc))
    except (LiftedILCError, KeyError, TypeError, ValueError) as exc:
        res.problems.append(("run.json: noreset", "recomputable", f"cannot: {exc}"))
        return
    if mine is None or not isinstance(stored, dict):
        res.problems.append(("run.json: noreset", "the no-reset verdict of a reset = false "
                             "scenario", "none" if mine is None else stored))
        return
    for key in ("model", "verdict"):
        if stored.get(key) != mine[key]:
            res.problems.append((f"run.json: noreset.{key}", stored.get(key), mine[key]))
    for key in ("bound", "rho_lower"):
        a, b = stored.get(key), mine[key]
        if a is None or b is None:
            ok = a is None and b is None                   # no lower bound computed
        else:
            ok = _bound_ok(a, b) if key == "bound" else (
                isinstance(a, (int, float)) and _bound_ok(b, a))   # a lower bound: one-sided
        if not ok:
            res.problems.append((f"run.json: noreset.{key}", a, b))
    res.checked.append("run.json's no-reset verdict")


def _recompute_history(folder: Path, state, res: FolderVerification) -> None:
    journal = _journal(folder)
    for k, t in enumerate(state.trials):
        u, e = np.asarray(t["u"], float), np.asarray(t["e"], float)
        want, _ = _limited(np.asarray(state.law.update(u, e), float), state.run)
        got = np.asarray(t["u_next"], float)
        scale = max(float(np.max(np.abs(want))), np.finfo(float).tiny)
        if got.shape != want.shape or float(np.max(np.abs(got - want))) > HISTORY_RTOL * scale:
            res.problems.append((f"trials/trial-{k:04d}.json: u_next", "recorded",
                                 "another input than the law computes from its u and e"))
            continue
        if k + 1 < len(state.trials) and not np.array_equal(
                np.asarray(state.trials[k + 1]["u"], float), got) \
                and state.trials[k + 1].get("input_source") == "planned":
            res.problems.append((f"trials/trial-{k + 1:04d}.json: u", "the planned input",
                                 "differs from trial k's u_next"))
        withheld = t.get("withheld") and not (k < len(journal)
                                              and journal[k].get("released"))
        path = folder / _input_name(k + 1)
        if not withheld:
            if not path.is_file():
                res.problems.append((path.name, "written", "missing"))
                continue
            vals = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)[:, 1:].ravel()
            if vals.shape != got.shape or not np.array_equal(vals, got):
                res.problems.append((path.name, "trial's u_next", "other values"))
    res.checked.append(f"the history ({len(state.trials)} trial(s))")


__all__ = ["HISTORY_RTOL", "verify_run"]
