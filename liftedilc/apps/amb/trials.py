"""``liftedilc init`` on a bearing scenario file (``preset = ...``): the offline trial loop.

The run is the law that ``liftedilc certify`` certifies for the same file, on the same
lifted ILC channel, with the same certificate (the trial map of the classical scheme; the
composite scheme shares it: the observer changes the forcing term, not ``T``):

* **physical preset**: the ILC signal is a correction added to the inner loop's
  *setpoint* (metres, samples ``0..N-1``), the error ``e = r - y`` is the displacement
  error (metres, samples ``1..N``); the law is ``u_k+1 = u_k + Q_L e_k`` with
  ``Q_L = (G_c^T G_c + beta I)^-1 G_c^T`` on the closed loop ``G_c`` (setpoint to
  displacement), the trial map ``T = I - G_c Q_L``.
* **published preset**: refused. Its real-time loop (``P`` as the only feedback) is
  unstable, so there is no machine to run trials on (``liftedilc certify`` shows why).

The run folder is the generic one (:mod:`liftedilc.scenario.trials`), so ``learn``, the
history, the prediction and the mismatch alarm work unchanged and ``learn`` never needs
the bearing's model: ``Q_L`` is exactly norm-optimal ILC with ``we = 1``, ``wdu = beta``
on ``G_c``, so the run stores ``G_c``'s Markov parameters (``data/plant-impulse-...csv``,
written with 17 significant digits) and that law as a generic scenario; ``init`` rebuilds
it from the written files before the folder appears and refuses when the rebuilt law
differs from the preset's on fixed probes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from liftedilc.apps.amb.presets import PHYSICAL_BETA, Scenario
from liftedilc.apps.amb.scenariofile import ScenarioFile, load_scenario
from liftedilc.certification import certify
from liftedilc.errors import ScenarioError, UnstableLoopError
from liftedilc.operators import as_operator
from liftedilc.scenario.data import write_signal
from liftedilc.scenario.trials import RunDesign, init_prebuilt, refuse_existing_run

#: The signals of a bearing run: ILC input unit by ``Scenario.ilc_input``, error unit.
INPUT_UNITS = {"setpoint": "m", "voltage": "V"}
ERROR_UNIT = "m"

_IMPULSE = "plant-impulse-closed-loop.csv"


def _reference_file(sf: ScenarioFile) -> tuple[str, str, bytes]:
    """The first ``[report] references`` entry on the error window (samples ``1..N``)."""
    sc = sf.scenario
    name = sf.references[0]
    r = np.asarray(sc.reference(name), float)[1:]
    text = write_signal(sc.dt, dt=sc.dt, values=r, name="r", unit=ERROR_UNIT)
    return name, f"reference-file-{name}.csv", text.encode()


def _trial_map(sf: ScenarioFile):
    sc = sf.scenario
    try:
        return sc.trial_map("classical")
    except UnstableLoopError as exc:
        raise ScenarioError(
            f"{sf.source}: preset {sc.name!r}: the real-time loop is unstable, so no trial "
            f"can be run on it and there is no offline loop to start ({' '.join(str(exc).split())}"
            "); liftedilc certify shows what fails") from exc


def _sigma(sf: ScenarioFile) -> float:
    """``[noise] sigma`` [m] when the file sets it (the bearing reader checks it), else 0.

    Only a value the user wrote widens ``learn``'s alarm level; a design default does not.
    """
    return float(sf.raw.get("noise", {}).get("sigma", 0.0))


def _beta(sf: ScenarioFile) -> float:
    return float(sf.raw.get("design", {}).get("beta", PHYSICAL_BETA))


def bearing_run_design(sf: ScenarioFile, *, progress=None) -> RunDesign:
    """The :class:`~liftedilc.scenario.trials.RunDesign` of a bearing scenario file.

    Parameters
    ----------
    sf : ScenarioFile
        The parsed bearing file (:func:`~liftedilc.apps.amb.scenariofile.load_scenario`).
    progress : callable, optional
        Receives one line per step (default: silent).

    Returns
    -------
    RunDesign
        The certified law on the setpoint channel (input and error in metres, shift 1),
        the closed loop's Markov parameters and the reference as data files, and the
        generic scenario ``learn`` rebuilds the law from.

    Raises
    ------
    ScenarioError
        For the published preset (unstable real-time loop), a law with a real-time part
        or an ILC input other than the setpoint, or a closed loop that is not causal with
        shift 1.

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> from liftedilc.apps.amb.trials import bearing_run_design
    >>> d = bearing_run_design(parse_scenario({"preset": "tang2019-physical",
    ...                                        "trial": {"N": 50}}))
    >>> d.N, d.shift, d.units, d.scenario_data["law"]["type"]
    (50, 1, ('m', 'm'), 'norm-optimal')
    """
    say = progress or (lambda m: None)
    sc: Scenario = sf.scenario
    say(f"{sc.name}: trial map of the ILC channel ({sc.ilc_input}, N = {sc.N})")
    tm = _trial_map(sf)
    if sc.law.P is not None or sc.ilc_input != "setpoint":
        raise ScenarioError(f"{sf.source}: preset {sc.name!r}: only a law without a real-time "
                            "part on the setpoint has an offline trial loop here")
    say(f"{sc.name}: certifying the trial map (N = {sc.N})")
    # The certify command's call on the same map (apps.amb.analysis.analyze_scenario).
    cert = certify(tm.T, label=f"{sc.name}: trial map T (classical)", evidence="all")
    # The map Q_L was designed on (presets._physical); the trial map's H is the same closed
    # loop by lifted algebra, equal to it to about 1e-12 relative (rounding).
    Gc = sc.inner_loop().maps(sc.N).y_setpoint
    taps, lead = as_operator(Gc).toeplitz_taps()
    shift = int(Gc.shift)
    if lead != 0 or shift != 1:
        raise ScenarioError(f"{sf.source}: the closed loop is not causal with shift 1 "
                            f"(lead {lead}, shift {shift})")
    h = np.concatenate([np.zeros(shift), np.asarray(taps, float)])
    impulse = write_signal(0.0, dt=sc.dt, values=h, name="h",
                           unit=f"{ERROR_UNIT}/{INPUT_UNITS['setpoint']}")
    ref_name, ref_file, ref_bytes = _reference_file(sf)
    beta = _beta(sf)
    data = {"schema": 1, "name": sf.name,
            "plant": {"impulse": _IMPULSE, "shift": shift,
                      "input_unit": INPUT_UNITS["setpoint"], "output_unit": ERROR_UNIT},
            "law": {"type": "norm-optimal", "we": 1.0, "wdu": beta, "wu": 0.0},
            "reference": {"type": "csv", "file": ref_file},
            "trial": {"N": sc.N, "dt": sc.dt, "trials": sc.trials}}
    channel = (f"ILC input u: correction added to the inner loop's setpoint [m], samples "
               f"0..{sc.N - 1}; error e = r - y, rotor displacement [m], samples 1..{sc.N} "
               f"(reference in data/{ref_file}: the {ref_name!r} reference)")
    record = {"family": "current_iteration", "name": sc.law.name, "P": None,
              "Q": f"Q_L = (Gc^T Gc + beta I)^-1 Gc^T, beta = {beta:g} (dense N x N)",
              "rebuilt_as": f"norm-optimal (we = 1, wdu = {beta:g}) on data/{_IMPULSE}"}
    origin = {"preset": sc.name, "scenario_file": str(Path(sf.source).resolve()),
              "description": sc.description, "schemes": "classical and composite (same T)",
              "scenario": sf.raw}
    return RunDesign(
        name=sf.name, N=sc.N, dt=sc.dt, G=Gc, law=sc.law, certificate=cert,
        space="error", shift=shift, units=(INPUT_UNITS["setpoint"], ERROR_UNIT),
        scenario_data=data, data_files={_IMPULSE: impulse.encode(), ref_file: ref_bytes},
        source=str(Path(sf.source).resolve()), sigma=_sigma(sf), channel=channel,
        origin=origin, law_record=record)


def init_bearing_run(scenario: str | os.PathLike, out: str | os.PathLike, *,
                     progress=None) -> dict:
    """``liftedilc init BEARING.toml --out RUN``: the preset's law, certified, as a run.

    Parameters
    ----------
    scenario : path
        The bearing scenario file (``preset = ...``).
    out : path
        The run folder to create; it must not exist.
    progress : callable, optional
        Receives one line per step (default: silent).

    Returns
    -------
    dict
        The run description (``run.json``'s body).

    Raises
    ------
    ScenarioError
        For a malformed file or a preset without an offline loop (see the module docs).
    RunError
        When ``out`` exists (checked before any computing).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.apps.amb.trials import init_bearing_run
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "s.toml").write_text('preset = "tang2019-physical"\\n[trial]\\nN = 50\\n')
    >>> run = init_bearing_run(d / "s.toml", d / "run")
    >>> run["N"], run["space"], (d / "run" / "run.json").is_file()
    (50, 'error', True)
    """
    refuse_existing_run(out)
    sf = load_scenario(scenario)
    design = bearing_run_design(sf, progress=progress)
    return init_prebuilt(design, out, progress=progress)


__all__ = ["INPUT_UNITS", "ERROR_UNIT", "bearing_run_design", "init_bearing_run"]
