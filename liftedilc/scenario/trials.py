"""The offline trial loop: ``liftedilc init`` and ``liftedilc learn``, safe under ``kill -9``.

``init SCENARIO.toml --out RUN`` builds and certifies the law and writes the run folder
(first into a temporary sibling, then renamed into place: it appears complete or not at
all)::

    RUN/run.json          what the run is: the scenario (what regenerates the lifted plant
                          and the law), N, dt, units, shift, the certified bound,
                          tolerances, limits, the law's record, a fingerprint of plant and
                          law, what the signals are (``channel``) and, for a design made
                          from another format (a bearing preset), its ``origin``
    RUN/data/             copies of the scenario's data files (FRF, impulse, reference)
    RUN/certificate.json  the trial map's certificate (``liftedilc verify``)
    RUN/u_0.csv           the first input (zeros)
    RUN/journal.json      the committed history: trial files and their hashes
    RUN/trials/           one immutable file per trial, trial-0000.json, ...

``learn RUN --error e_k.csv [--input u_k.csv]`` records trial ``k``: it validates the
error (length, sample time, unit, finite values), computes ``u_{k+1} = law.update(u_k,
e_k)`` projected onto ``[limits]`` when set (``u_max`` alone: clipping; with the rate limit
``du_max``: the Euclidean projection :func:`liftedilc.laws.project_input`), compares the
measured norm with the certificate's prediction and writes ``trials/trial-k.json`` and
``u_{k+1}.csv``, then the journal.

A MIMO scenario (``run.json`` records ``outputs`` p and ``inputs`` m) has one CSV value
column per channel; inside, signals are stacked time-major (``docs/theory/mimo.md``).

A design made elsewhere (``liftedilc.apps.amb.trials`` for the bearing's preset files) is
written by :func:`init_prebuilt` as a :class:`RunDesign` whose stored generic scenario
rebuilds its law; ``learn`` does not know the difference.

Crash safety: every file is written to a temporary name, flushed and fsynced, and then
*linked* to its final name (``os.link`` fails when the name exists, so no file is ever
rewritten); only ``journal.json`` is replaced, by an atomic rename. Temporary files are
never read. On start, ``learn`` checks the journal against the trial files: a trial file
written just before an interruption (complete, since it appeared by a link) is adopted
(roll forward); anything else inconsistent is refused with the reason.

The prediction (``docs/theory/convergence.md``): for an incremental law the error obeys
``e_k = T e_{k-1}`` on the design model, so ``||e_k|| <= U ||e_{k-1}||`` with the
certified ``U >= ||T||_2``; for a Q-filtered law the input increments obey
``u_{k+1} - u_k = T (u_k - u_{k-1})``. Measurement noise of standard deviation ``sigma``
adds at most about ``3 sigma sqrt(N)`` per trial (a 3-sigma allowance, not a proof); the
alarm fires when the measured value exceeds ``U * previous * (1 + tolerance)`` plus that
allowance: the model the certificate is about is not the machine.

A scenario with ``[trial] reset = false`` (a machine that does not reset) gets **no**
per-trial prediction and no alarm: ``init`` certifies its no-reset map and records the
verdict (``run.json`` ``noreset``), but ``||M||_W < 1`` contracts a weighted norm of the
carried state and the error (or input); the state is not measured, and ``||e_k||`` may grow
from one trial to the next while the map converges. The reset map's ``||T||_2`` says nothing
about trials back to back, so no prediction is made from it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import sys
import tempfile
from dataclasses import KW_ONLY, dataclass
from pathlib import Path

import numpy as np

from liftedilc.errors import ScenarioError
from liftedilc.jsonio import decode_floats, dumps, roundtrip, strict_loads
from liftedilc.laws import input_length, project_input
from liftedilc.operators import as_operator
from liftedilc.operators.statespace import current_markov_policy, markov_policy
from liftedilc.outputs import current_umask
from liftedilc.scenario.build import build_model, certify_model
from liftedilc.scenario.claims import portable_scenario
from liftedilc.scenario.data import read_signal, write_signal
from liftedilc.scenario.schema import load_generic, parse_generic

RUN_SCHEMA = "liftedilc-run/1"
TRIAL_DIGITS = 4


class RunError(ScenarioError):
    """A run folder that is inconsistent, or a trial that cannot be recorded.

    A :class:`~liftedilc.errors.ScenarioError` (so a ``ValueError``).

    Examples
    --------
    >>> import tempfile
    >>> from liftedilc.scenario.trials import RunError, open_run
    >>> try:
    ...     open_run(tempfile.mkdtemp())
    ... except RunError as exc:
    ...     print(str(exc).split(" (")[0].split(" ", 1)[1])
    is not a liftedilc run folder
    """


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _temp(folder: Path, name: str, data: bytes) -> str:
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            # mkstemp makes 0600; a run folder is read by colleagues like any file open() makes.
            os.fchmod(fh.fileno(), 0o666 & ~current_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def write_once(path: Path, data: bytes) -> None:
    """Create ``path`` with ``data`` atomically; never replace an existing file.

    The data goes to a temporary file (fsynced), which is then linked to ``path``: the
    name appears with its complete content or not at all.

    Parameters
    ----------
    path : Path
        The file to create (its folder must exist).
    data : bytes
        Its content.

    Raises
    ------
    FileExistsError
        When ``path`` exists (its content is left alone).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.trials import write_once
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "trial-0000.json"
    >>> write_once(path, b"{}")
    >>> try:
    ...     write_once(path, b"other")
    ... except FileExistsError:
    ...     print(path.read_bytes())
    b'{}'
    """
    tmp = _temp(path.parent, path.name, data)
    try:
        os.link(tmp, path)
    finally:
        os.unlink(tmp)
    _fsync_dir(path.parent)


def replace_atomically(path: Path, data: bytes) -> None:
    """Replace ``path`` by an atomic rename (the journal: the only file ever replaced).

    Parameters
    ----------
    path : Path
        The file to create or replace (its folder must exist).
    data : bytes
        Its new content.

    Raises
    ------
    OSError
        When the folder cannot be written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.trials import replace_atomically
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "journal.json"
    >>> replace_atomically(path, b"1")
    >>> replace_atomically(path, b"2")
    >>> path.read_bytes()
    b'2'
    """
    tmp = _temp(path.parent, path.name, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _sealed(body: dict) -> bytes:
    """JSON with its own hash, so that a record is checked before it is believed."""
    text = dumps(body, indent=None)
    return dumps({"body": body, "sha256": _sha(text.encode())}, indent=None).encode() + b"\n"


def _unseal(path: Path) -> dict:
    try:
        rec = strict_loads(path.read_bytes())        # duplicate keys refused
        body = rec["body"]
        ok = _sha(dumps(body, indent=None).encode()) == rec["sha256"]
        body = decode_floats(body)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunError(f"{path} is not a readable liftedilc record: {exc}") from exc
    if not ok:
        raise RunError(f"{path} does not match its own hash (changed after it was written)")
    return body


def _trial_name(k: int) -> str:
    return f"trial-{k:0{TRIAL_DIGITS}d}.json"


def _input_name(k: int) -> str:
    return f"u_{k}.csv"


# -- init ----------------------------------------------------------------------------------
def _noise_gain(law, N: int, n_in: int) -> float:
    """``||e -> law.update(0, e)||_2`` (dense, by unit vectors): noise to input increments."""
    M = np.column_stack([np.asarray(law.update(np.zeros(n_in), np.eye(N)[:, j]), float)
                         for j in range(N)])
    return float(np.linalg.norm(M, 2))


@dataclass(frozen=True)
class RunDesign:
    """What a run folder is made of: a designed law on its lifted plant, and its certificate.

    :func:`init_run` makes one from a generic scenario file; an application makes one from
    its own scenario format (:mod:`liftedilc.apps.amb.trials` for the bearing's presets) and
    writes it with :func:`init_prebuilt`. ``learn`` never sees where a design came from: it
    rebuilds ``G`` and ``law`` from ``scenario_data`` (a generic scenario, with its data
    files in ``RUN/data``) and checks them against the responses recorded at init.

    Parameters
    ----------
    name, N, dt, G, law, certificate, space, shift, units, scenario_data, data_files, \
source, tolerance, sigma, u_max, du_max, channel, origin, law_record
        As in Attributes.
    outputs, inputs : int
        Output and input channels (a MIMO plant: signals time-major, one CSV column each).
    u0 : tuple of float or None
        The first input (``None``: zeros); see :func:`reference_start`.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import portable_scenario
    >>> from liftedilc.scenario.trials import RunDesign
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 5, "dt": 0.01}})
    >>> model = build_model(sc)
    >>> design = RunDesign(name="lag", N=sc.N, dt=sc.dt, G=model.G, law=model.law,
    ...                    certificate=certify_model(model), space=model.space,
    ...                    shift=model.shift, units=sc.units,
    ...                    scenario_data=portable_scenario(sc)[0], data_files={},
    ...                    source="lag.toml")
    >>> design.n_in, design.certificate.verdict
    (5, 'monotonic')

    Attributes
    ----------
    name : str
        The run's label.
    N, dt : int, float
        Samples per trial (error window) and sample time [s].
    G : operator
        The lifted map the law acts on, over the law's input window.
    law : LearningLaw
    certificate : Certificate
        Of the trial map ``T`` (``space``: ``"error"``, ``e_k+1 = T e_k``; or ``"input"``).
    space : str
    shift : int
        Samples from the input window to the error window.
    units : (str, str)
        Units of the ILC input and of the error.
    scenario_data : dict
        A generic scenario (:func:`~liftedilc.scenario.schema.parse_generic`) that rebuilds
        ``G`` and ``law``; data file names in it are relative to ``RUN/data``.
    data_files : mapping of str to bytes
        The files ``scenario_data`` names, written to ``RUN/data``.
    source : str
        The scenario file the design came from.
    tolerance, sigma, u_max, du_max : float, float, float or None, float or None
        ``[learn] tolerance``, ``[noise] sigma`` (error unit), ``[limits] u_max`` (input
        unit) and ``du_max`` (input unit per sample).
    channel : str
        What the ILC input and the error are, in words (printed by ``init``).
    origin : dict or None
        Where the design came from when it is not a generic file (e.g. a preset).
    law_record : dict or None
        The law's record for ``run.json`` (default ``law.record()``).
    """

    name: str
    N: int
    _: KW_ONLY
    dt: float
    G: object
    law: object
    certificate: object
    space: str
    shift: int
    units: tuple[str, str]
    scenario_data: dict
    data_files: dict
    source: str
    tolerance: float = 0.05
    sigma: float = 0.0
    u_max: float | None = None
    du_max: float | None = None
    channel: str = ""
    origin: dict | None = None
    law_record: dict | None = None
    #: Output and input channels (a MIMO plant: signals time-major, one CSV column each).
    outputs: int = 1
    inputs: int = 1
    #: The first input ``u_0`` (``None``: zeros); see :func:`reference_start`.
    u0: tuple | None = None
    #: ``[trial] reset = false``: the no-reset certificate's verdict, bound and reason
    #: (:func:`noreset_summary`); ``learn`` then makes no per-trial prediction.
    noreset: dict | None = None

    @property
    def n_in(self) -> int:
        """Samples of the law's input window (``input_length(law)``)."""
        return input_length(self.law)


def _generic_channel(sc) -> str:
    where = "the plant input" if sc.loop is None else "the inner loop's setpoint"
    return (f"ILC input u: added to {where} [{sc.units[0]}], the input window; error e = r - y "
            f"[{sc.units[1]}], the error window")


def init_run(scenario: str | os.PathLike, out: str | os.PathLike, *, progress=None,
             start: str = "zero") -> dict:
    """``liftedilc init SCENARIO.toml --out RUN``: design, certify, write the run folder.

    ``start="reference"``: ``u_0 = r`` (:func:`reference_start`), else zeros. A plant
    that is not stable without a ``[loop]`` gets a warning on stderr.

    Parameters
    ----------
    scenario : path
        The generic scenario file (TOML).
    out : path
        The run folder to create (must not exist).
    progress : callable, optional
        Called with one message per step.
    start : {"zero", "reference"}
        The first input.

    Returns
    -------
    dict
        The run description (``run.json``'s body): N, dt, units, the certified ``upper``
        and ``verdict``, the law's record, the scenario ...

    Raises
    ------
    ScenarioError
        For a malformed scenario, or ``start="reference"`` without a ``[loop]``.
    RunError
        When ``out`` exists (a run's history is never replaced).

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
    >>> from liftedilc.scenario.trials import init_run, learn
    >>> run = init_run(d / "lag.toml", d / "run")
    >>> run["N"], run["verdict"], run["space"]
    (5, 'monotonic', 'error')
    >>> sorted(p.name for p in (d / "run").iterdir())
    ['certificate.json', 'data', 'journal.json', 'run.json', 'trials', 'u_0.csv']
    """
    say = progress or (lambda m: None)
    refuse_existing_run(out)
    sc = load_generic(scenario)
    say(f"building the {sc.law['type']} law on the lifted plant (N = {sc.N})")
    model = build_model(sc)
    from liftedilc.scenario.jobs import open_loop_warning

    if (warning := open_loop_warning(model)) is not None:
        print(f"liftedilc: warning: {warning}", file=sys.stderr)
    say("certifying the trial map")
    cert = certify_model(model)
    p, m = _channels(sc, model)
    raw, copies = portable_scenario(sc)
    design = RunDesign(
        name=sc.name, N=sc.N, dt=sc.dt, G=model.G, law=model.law, certificate=cert,
        space=model.space, shift=model.shift, units=sc.units, scenario_data=raw,
        data_files={name: src.read_bytes() for name, src in copies.items()},
        source=str(Path(scenario).resolve()), tolerance=sc.tolerance, sigma=sc.sigma,
        u_max=sc.u_max, du_max=sc.du_max, outputs=p, inputs=m,
        channel=_generic_channel(sc) + ("" if (p, m) == (1, 1) else
                                        f"; {m} input and {p} error channels, one CSV column "
                                        f"each (u_1 .. u_{m}, e_1 .. e_{p})"),
        u0=reference_start(sc, model) if start == "reference" else None,
        noreset=noreset_summary(model, say))
    return _write_run(design, Path(out), check_rebuild=False)


def noreset_summary(model, progress=None) -> dict | None:
    """The no-reset certificate of a ``[trial] reset = false`` scenario, for ``run.json``.

    A machine that does not reset carries its state from trial to trial: the reset map's
    ``||T||_2`` does not bound ``||e_k|| / ||e_k-1||`` there, so the run records what is
    proven for the declared model (the joint map ``M`` of carried state and error or
    input, :func:`~liftedilc.certification.noreset.certify_noreset`).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.
    progress : callable, optional
        Called with one message per step.

    Returns
    -------
    dict or None
        ``model``, ``verdict``, ``bound`` (``||M||_W``), ``rho_lower`` and ``reason``;
        ``None`` for a scenario that resets.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> from liftedilc.scenario.trials import noreset_summary
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5},
    ...                     "trial": {"N": 20, "dt": 0.01, "reset": False}})
    >>> s = noreset_summary(build_model(sc))
    >>> s["model"], s["verdict"]
    ('no reset', 'monotonic')
    """
    from liftedilc.scenario.noreset import noreset_certificate
    from liftedilc.scenario.noreset_keys import noreset_options

    sc = model.scenario
    opts = noreset_options(sc.raw, sc.source)
    if opts.reset:
        return None
    (progress or (lambda m: None))("certifying the no-reset map (trials back to back)")
    _, cert = noreset_certificate(model, opts)
    return {"model": cert.model, "verdict": cert.verdict, "bound": cert.bound,
            "rho_lower": cert.rho_lower, "reason": cert.reason}


def declares_noreset(run: dict) -> bool:
    """Whether a run's scenario declares a machine that does not reset (``reset = false``).

    Read from the stored scenario, so a run written before ``run.json`` recorded its
    ``noreset`` summary is recognized too.

    Parameters
    ----------
    run : dict
        ``run.json``'s body.

    Returns
    -------
    bool
        True for ``[trial] reset = false``.

    Examples
    --------
    >>> from liftedilc.scenario.trials import declares_noreset
    >>> declares_noreset({"scenario_data": {"trial": {"N": 5, "reset": False}}})
    True
    >>> declares_noreset({"scenario_data": {"trial": {"N": 5}}})
    False
    """
    trial = (run.get("scenario_data") or {}).get("trial") or {}
    return isinstance(trial, dict) and trial.get("reset", True) is False


def reference_start(sc, model) -> tuple:
    """``u_0 = r`` on the input window: trial 0 is the feedback loop tracking ``r``.

    With a ``[loop]`` the ILC input is added to the loop's setpoint; ``u_0 = 0`` runs trial 0
    with a zero setpoint (``e_0 = r``). This start puts the reference itself on the setpoint:
    input sample ``j`` (time ``(j - lead) dt``) gets ``r`` at that time (a CSV reference is
    held at its first and last values outside the error window). The certified map and the
    converged input are the same; only the first trials differ.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (a ``[loop]``, one channel).
    model : ScenarioModel
        Its built model (:func:`~liftedilc.scenario.build.build_model`).

    Returns
    -------
    tuple of float
        ``u_0`` on the input window (``input_length(law)`` samples), setpoint unit.

    Raises
    ------
    ScenarioError
        Without a ``[loop]`` (then ``u`` is the plant input, not a setpoint) or for MIMO.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model
    >>> from liftedilc.scenario.trials import reference_start
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "loop": {"num": [0.2], "den": [1.0], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 4, "dt": 0.01},
    ...                     "reference": {"type": "step", "amplitude": 2.0, "start": 0.02}})
    >>> reference_start(sc, build_model(sc))
    (0.0, 0.0, 2.0, 2.0)
    """
    if sc.loop is None:
        raise ScenarioError(f"{sc.source}: --start reference needs a [loop]: without one the "
                            "ILC input is the plant input, not a setpoint")
    n_in = model.n_in
    lead = n_in - sc.N
    if model.reference.size != sc.N:
        raise ScenarioError(f"{sc.source}: --start reference is for one channel")
    ref = sc.reference
    t = sc.dt * (np.arange(n_in) - lead)
    if ref["type"] == "harmonic":
        r = ref["amplitude"] * np.sin(2 * np.pi * ref["frequency"] * t)
    elif ref["type"] == "step":
        r = ref["amplitude"] * (t >= ref["start"]).astype(float)
    else:
        idx = np.clip(np.arange(n_in) - lead - model.shift, 0, sc.N - 1)
        r = np.asarray(model.reference, float)[idx]
    return tuple(float(v) for v in r)


def _channels(sc, model) -> tuple[int, int]:
    """``(p, m)``: output and input channels of the map the law acts on (1, 1 for SISO)."""
    p = model.reference.size // sc.N
    m = as_operator(model.G).shape[1] // model.n_in
    if (p, m) != (1, 1) and sc.du_max is not None:
        raise ScenarioError(f"{sc.source}: [limits] du_max: the rate limit of the trial loop "
                            f"is for one input channel; this map is {p} x {m} (remove du_max "
                            "or use u_max, which clips every channel)")
    return p, m


def refuse_existing_run(out: str | os.PathLike) -> None:
    """:class:`RunError` when ``out`` exists (checked before any computing).

    Parameters
    ----------
    out : path
        The run folder to be created.

    Raises
    ------
    RunError
        When ``out`` exists (a file or a folder, empty or not).

    Examples
    --------
    >>> import tempfile
    >>> from liftedilc.scenario.trials import refuse_existing_run
    >>> refuse_existing_run(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    liftedilc.scenario.trials.RunError: ... exists; a run's history is never replaced: ...
    """
    out = Path(out)
    if out.exists():
        raise RunError(f"{out} exists; a run's history is never replaced: choose another "
                       "folder")


def init_prebuilt(design: RunDesign, out: str | os.PathLike, *, progress=None) -> dict:
    """Write the run folder of a design made elsewhere (an application's scenario format).

    Before the folder is renamed into place, the law is rebuilt from ``design.scenario_data``
    exactly as ``learn`` will rebuild it and compared with ``design.G`` and ``design.law``
    on fixed probes: a generic form that does not reproduce the design is refused here,
    not at the first trial.

    Parameters
    ----------
    design : RunDesign
        The design, with the generic scenario that rebuilds it.
    out : path
        The run folder to create (must not exist).
    progress : callable, optional
        Called with one message per step.

    Returns
    -------
    dict
        The run description (``run.json``'s body).

    Raises
    ------
    RunError
        When ``out`` exists, or the stored scenario does not reproduce the design.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> from liftedilc.scenario.claims import portable_scenario
    >>> from liftedilc.scenario.trials import RunDesign, init_prebuilt
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 5, "dt": 0.01}})
    >>> model = build_model(sc)
    >>> design = RunDesign(name="lag", N=sc.N, dt=sc.dt, G=model.G, law=model.law,
    ...                    certificate=certify_model(model), space=model.space,
    ...                    shift=model.shift, units=sc.units,
    ...                    scenario_data=portable_scenario(sc)[0], data_files={},
    ...                    source="lag.toml")
    >>> run = init_prebuilt(design, pathlib.Path(tempfile.mkdtemp()) / "run")
    >>> run["name"], run["verdict"]
    ('lag', 'monotonic')
    """
    say = progress or (lambda m: None)
    refuse_existing_run(out)
    say("writing the run folder and checking that its stored scenario rebuilds the law")
    return _write_run(design, Path(out), check_rebuild=True)


def _write_run(design: RunDesign, out: Path, *, check_rebuild: bool) -> dict:
    refuse_existing_run(out)
    cert, N, dt = design.certificate, design.N, design.dt
    p, m = design.outputs, design.inputs
    noise_gain = 0.0 if design.space == "error" or design.sigma == 0 else \
        _noise_gain(design.law, N * p, design.n_in * m)
    record = design.law_record if design.law_record is not None else design.law.record()
    run = {"schema": RUN_SCHEMA, "name": design.name, "scenario": design.source,
           "N": N, "dt": dt, "n_in": design.n_in, "shift": design.shift,
           "input_unit": design.units[0], "output_unit": design.units[1],
           "space": design.space, "verdict": cert.verdict, "upper": cert.upper,
           "tolerance": design.tolerance, "sigma": design.sigma, "noise_gain": noise_gain,
           "u_max": design.u_max, "du_max": design.du_max, "channel": design.channel,
           "law": roundtrip(record, default=repr),
           "scenario_data": design.scenario_data,
           "fingerprint": _fingerprint(design.G, design.law, design.n_in * m, N * p)}
    if (p, m) != (1, 1):
        run.update(outputs=p, inputs=m)
    if current_markov_policy() == "checked":
        # How the law's Markov parameters were computed (operators.statespace.markov_route);
        # runs without the field were made by the block recursion alone and reopen by it.
        run["markov_policy"] = "checked"
    if design.origin is not None:
        run["origin"] = roundtrip(design.origin, default=repr)
    if design.u0 is not None:
        run["u0"] = [float(v) for v in design.u0]
    if design.noreset is not None:
        run["noreset"] = roundtrip(design.noreset, default=repr)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        tmp.chmod(0o777 & ~current_umask())       # mkdtemp makes 0700
        (tmp / "trials").mkdir()
        write_once(tmp / "run.json", _sealed(run))
        (tmp / "data").mkdir()
        for name, data in design.data_files.items():
            write_once(tmp / "data" / name, data)
        if check_rebuild:
            try:
                _rebuild(tmp, run)
            except (RunError, ScenarioError) as exc:
                raise RunError(f"{design.source}: the run's stored scenario does not rebuild "
                               f"the designed law ({exc}); nothing was written") from exc
        write_once(tmp / "certificate.json", (cert.to_json() + "\n").encode())
        write_once(tmp / _input_name(0), write_signal(
            -(design.n_in - N) * dt, dt=dt, values=np.zeros(design.n_in * m) if design.u0 is None
            else np.asarray(design.u0, float), name="u",
            unit=design.units[0], channels=m).encode())
        write_once(tmp / "journal.json", _sealed({"trials": []}))
        os.rename(tmp, out)           # fails if out appeared meanwhile: nothing is replaced
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _fsync_dir(out.parent)
    return run


def _fingerprint(G, law, n_in: int, N: int) -> dict:
    """Responses of plant and law to a fixed probe: the rebuilt model must reproduce them."""
    probe_u = np.cos(0.37 * np.arange(n_in))
    probe_e = np.sin(0.23 * np.arange(N) + 0.1)
    return {"G_probe": np.asarray(G @ probe_u, float).tolist(),
            "law_probe": np.asarray(law.update(probe_u, probe_e), float).tolist()}


#: Laws rebuilt in this process, by the hash of everything they were rebuilt from.
_REBUILT: dict[str, object] = {}
_REBUILT_MAX = 4


def _inputs_key(folder: Path, run: dict) -> str:
    """The hash of the stored scenario, the fingerprint and every data file's bytes."""
    h = hashlib.sha256(dumps([run["scenario_data"], run["fingerprint"]], indent=None,
                             default=str).encode())
    data = folder / "data"
    for p in sorted(data.iterdir()) if data.is_dir() else ():
        h.update(p.name.encode() + b"\0" + _sha(p.read_bytes()).encode())
    return h.hexdigest()


def _rebuild(folder: Path, run: dict):
    """The law bound to its lifted plant, regenerated from the stored scenario and checked.

    Within one process a law rebuilt and checked from byte-identical inputs (scenario,
    fingerprint, data files) is reused: a Python loop over ``learn`` does not redo a dense
    ``N x N`` build per trial. Each ``liftedilc learn`` command is a new process and
    always rebuilds.
    """
    key = _inputs_key(folder, run)
    if key in _REBUILT:
        return _REBUILT[key]
    sc = parse_generic(run["scenario_data"], source=str(folder / "run.json"),
                       base=folder / "data")
    model = build_model(sc)
    got = _fingerprint(model.G, model.law, model.n_in * run.get("inputs", 1),
                       sc.N * run.get("outputs", 1))
    for name, want in run["fingerprint"].items():
        a, b = np.asarray(got[name]), np.asarray(want)
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(b).max()):
            raise RunError(f"{folder}: the regenerated {name.split('_')[0]} does not reproduce "
                           "the one recorded at init (changed library or data files?)")
    while len(_REBUILT) >= _REBUILT_MAX:
        _REBUILT.pop(next(iter(_REBUILT)))
    _REBUILT[key] = model.law
    return model.law


# -- the run's state -----------------------------------------------------------------------
@dataclass
class RunState:
    """A run folder after its consistency check: description, law, committed trials.

    Made by :func:`open_run`.

    Parameters
    ----------
    folder : Path
        The run folder.
    run : dict
        ``run.json``'s body.
    law : LearningLaw
        The law regenerated from the stored scenario.
    trials : list of dict
        The committed trial records, in order.
    recovered : bool
        Whether a trial written before an interruption was adopted.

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
    >>> from liftedilc.scenario.trials import init_run, learn
    >>> run = init_run(d / "lag.toml", d / "run")
    >>> from liftedilc.scenario.data import write_signal
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> rec = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.trials import open_run
    >>> state = open_run(d / "run")
    >>> state.next_index, state.planned_input().tolist()
    (1, [0.5, 0.5, 0.5, 0.5, 0.5])
    """

    folder: Path
    run: dict
    law: object
    trials: list[dict]
    recovered: bool

    @property
    def next_index(self) -> int:
        """The index ``k`` of the next trial to record (the number committed)."""
        return len(self.trials)

    def planned_input(self) -> np.ndarray:
        """``u_k`` for the next trial ``k`` (zeros, or the last trial's ``u_{k+1}``)."""
        if not self.trials:
            if self.run.get("u0") is not None:
                return np.asarray(self.run["u0"], float)
            return np.zeros(self.run["n_in"] * self.run.get("inputs", 1))
        return np.asarray(self.trials[-1]["u_next"], float)


def run_markov_policy(folder: str | os.PathLike) -> str:
    """The Markov-parameter policy a run folder was made with (``run.json``).

    ``"checked"`` when recorded, else ``"blocks"``: a run made before the field had its
    law computed by the block recursion alone, and is reopened, continued and verified
    by it (:func:`~liftedilc.operators.statespace.markov_policy`).

    Parameters
    ----------
    folder : path
        A run folder (``liftedilc init``); one without a readable ``run.json`` gives
        ``"blocks"`` (opening it reports the problem).

    Returns
    -------
    str
        ``"checked"`` or ``"blocks"``.

    Examples
    --------
    >>> import tempfile
    >>> from liftedilc.scenario.trials import run_markov_policy
    >>> run_markov_policy(tempfile.mkdtemp())
    'blocks'
    """
    try:
        run = _unseal(Path(folder) / "run.json")
    except RunError:
        return "blocks"
    return "checked" if run.get("markov_policy") == "checked" else "blocks"


def by_run_policy(fn):
    """Run ``fn(folder, ...)`` under the folder's :func:`run_markov_policy`."""
    @functools.wraps(fn)
    def wrapper(folder, *args, **kwargs):
        with markov_policy(run_markov_policy(folder)):
            return fn(folder, *args, **kwargs)
    return wrapper


def _journal(folder: Path) -> list[dict]:
    return _unseal(folder / "journal.json")["trials"]


@by_run_policy
def open_run(folder: str | os.PathLike, *, repair: bool = True) -> RunState:
    """Check a run folder and load it; roll forward a trial written before a crash.

    Parameters
    ----------
    folder : path
        The run folder.
    repair : bool
        Commit an adopted trial to the journal (``False``: read only, as ``status`` and
        ``verify`` do).

    Returns
    -------
    RunState
        The run, its law and its committed trials.

    Raises
    ------
    RunError
        Naming what is inconsistent (a missing or changed file, a gap in the history).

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
    >>> from liftedilc.scenario.trials import init_run, learn
    >>> run = init_run(d / "lag.toml", d / "run")
    >>> from liftedilc.scenario.trials import open_run
    >>> state = open_run(d / "run")
    >>> state.next_index, state.recovered
    (0, False)
    """
    folder = Path(folder)
    if not (folder / "run.json").is_file():
        raise RunError(f"{folder} is not a liftedilc run folder (no run.json; make one with "
                       "liftedilc init)")
    run = _unseal(folder / "run.json")
    if run.get("schema") != RUN_SCHEMA:
        raise RunError(f"{folder}/run.json: schema {run.get('schema')!r} is not {RUN_SCHEMA}")
    law = _rebuild(folder, run)
    entries = _journal(folder)
    trials = []
    for k, ent in enumerate(entries):
        p = folder / "trials" / ent["name"]
        if ent["name"] != _trial_name(k) or not p.is_file() or _sha(p.read_bytes()) != \
                ent["sha256"]:
            raise RunError(f"{folder}: trial {k} ({ent['name']}) is missing or changed since "
                           "it was committed")
        trials.append(_unseal(p))
    recovered = False
    names = sorted(p.name for p in (folder / "trials").glob("trial-*.json"))
    extra = [n for n in names if n not in {e["name"] for e in entries}]
    if extra and extra != [_trial_name(len(entries))]:
        raise RunError(f"{folder}: trial files {', '.join(extra)} are not in the journal "
                       f"(committed: {len(entries)} trials); the history has a gap")
    if extra:
        rec = _unseal(folder / "trials" / extra[0])
        if rec.get("k") != len(entries):
            raise RunError(f"{folder}/trials/{extra[0]} records trial {rec.get('k')!r}")
        if repair:
            _commit(folder, entries, extra[0], rec)
        trials.append(rec)
        recovered = True
    return RunState(folder, run, law, trials, recovered)


def _ensure_input_file(folder: Path, k: int, u: np.ndarray, run: dict) -> Path:
    """``u_k.csv``, written once; an existing one must hold exactly ``u``."""
    path = folder / _input_name(k)
    text = write_signal(-(run["n_in"] - run["N"]) * run["dt"], dt=run["dt"], values=u, name="u",
                        unit=run["input_unit"], channels=run.get("inputs", 1)).encode()
    try:
        write_once(path, text)
    except FileExistsError:
        if path.read_bytes() != text:
            raise RunError(f"{path} exists with other values than trial {k - 1}'s record "
                           "(edited by hand?); the run is refused") from None
    return path


def _commit(folder: Path, entries: list[dict], name: str, rec: dict) -> None:
    """Write the next input file (unless withheld), then the journal (the commit point)."""
    if not rec.get("withheld"):
        _ensure_input_file(folder, rec["k"] + 1, np.asarray(rec["u_next"], float),
                           _unseal(folder / "run.json"))
    data = (folder / "trials" / name).read_bytes()
    replace_atomically(folder / "journal.json", _sealed(
        {"trials": [*entries, {"name": name, "sha256": _sha(data)}]}))


def _release(folder: Path, state: RunState) -> dict:
    """``--accept-mismatch`` on a withheld trial: write its ``u_k+1`` and journal the release."""
    rec = state.trials[-1]
    entries = _journal(folder)
    _ensure_input_file(folder, rec["k"] + 1, np.asarray(rec["u_next"], float), state.run)
    entries[-1] = {**entries[-1], "released": True}
    replace_atomically(folder / "journal.json", _sealed({"trials": entries}))
    return dict(rec, duplicate=True, released=True)


def _withheld(folder: Path, state: RunState) -> bool:
    """The last trial's input was withheld after an alarm and not released."""
    if not state.trials or not state.trials[-1].get("withheld"):
        return False
    return not _journal(folder)[-1].get("released", False)


# -- learn ---------------------------------------------------------------------------------
def _prediction(state: RunState, e: np.ndarray, du: np.ndarray) -> dict:
    """The certificate's prediction for this trial and whether the data contradict it."""
    run = state.run
    U, tol, N = run["upper"], run["tolerance"], run["N"]
    noise = 3.0 * run["sigma"] * np.sqrt(N * run.get("outputs", 1))   # samples of e_k
    if run["space"] == "error":
        measured = float(np.linalg.norm(e))
        prev = None if not state.trials else state.trials[-1]["e_norm"]
        slack = (1.0 + U) * noise
        what = "||e_k||_2"
        first = state.trials[0]["e_norm"] if state.trials else measured
        cumulative = first * U ** len(state.trials)
    else:
        measured = float(np.linalg.norm(du))
        prev = None if not state.trials else state.trials[-1]["du_norm"]
        slack = 2.0 * run["noise_gain"] * noise
        what = "||u_k+1 - u_k||_2"
        first = state.trials[0]["du_norm"] if state.trials else measured
        cumulative = first * U ** len(state.trials)
    if prev is None or declares_noreset(run):
        # No reset: the no-reset certificate contracts a weighted norm of (carried state,
        # error or input); the state is not measured, so no bound on this trial's norm
        # from the previous one is proven, and no alarm is raised from one.
        return {"quantity": what, "measured": measured, "bound": None, "allowed": None,
                "cumulative": None, "alarm": False,
                **({"no_reset": True} if declares_noreset(run) else {})}
    bound = U * prev
    allowed = bound * (1.0 + tol) + slack
    return {"quantity": what, "measured": measured, "bound": bound, "allowed": allowed,
            "cumulative": cumulative, "alarm": bool(measured > allowed)}


def _limited(u_next: np.ndarray, run: dict) -> tuple[np.ndarray, dict]:
    """``u_k+1`` projected onto ``[limits]`` and what the projection did.

    Box limits alone (``u_max``) are clipping, which is the Euclidean projection onto a
    box; with a rate limit (``du_max``) the projection is a QP
    (:func:`liftedilc.laws.project_input`). The feedforward is zero before the input
    window, so the step into its first sample is limited too (``previous = 0``).
    """
    u_max, du_max = run["u_max"], run.get("du_max")
    if du_max is None:
        if u_max is None or np.max(np.abs(u_next)) <= u_max:
            return u_next, {"active": False, "status": "inactive"}
        return np.clip(u_next, -u_max, u_max), {"active": True, "status": "clipped"}
    box = {} if u_max is None else {"lower": -u_max, "upper": u_max}
    res = project_input(u_next, rate_max=du_max, previous=0.0, **box)
    return np.asarray(res.u, float), {"active": bool(res.active), "status": res.status,
                                      "distance": float(res.distance)}


@by_run_policy
def learn(folder: str | os.PathLike, error: str | os.PathLike,
          input_file: str | os.PathLike | None = None, *,
          accept_mismatch: bool = False) -> dict:
    """``liftedilc learn RUN --error e_k.csv [--input u_k.csv]``: record trial ``k``.

    Returns the trial record (``alarm`` True when the data contradict the prediction;
    ``duplicate`` True when this error file was recorded already before an interruption).

    After a MODEL MISMATCH alarm the trial is recorded but its next input is **withheld**
    (``withheld`` True, no ``u_k+1.csv``): the certificate says nothing about the machine.
    ``accept_mismatch=True`` releases it -- in the same call, or afterwards with the same
    error file (the release is journaled); until then the next trial is refused.

    Parameters
    ----------
    folder : path
        The run folder.
    error : path
        The measured error of trial ``k`` (CSV ``time [s], e``: ``N`` samples of the
        error window, output unit).
    input_file : path, optional
        The input actually applied (default: the planned ``u_k.csv``).
    accept_mismatch : bool
        Release the next input after a MODEL MISMATCH alarm.

    Returns
    -------
    dict
        The trial record: ``k``, ``e``, ``u``, ``u_next``, ``e_norm``, ``prediction``,
        ``alarm``, ``withheld``, ``duplicate`` ...

    Raises
    ------
    ScenarioError
        For an error or input file of the wrong length, sample time, unit or non-finite.
    RunError
        For an inconsistent run folder, an error file identical to the last trial's, or a
        trial after a withheld input.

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
    >>> from liftedilc.scenario.trials import init_run, learn
    >>> run = init_run(d / "lag.toml", d / "run")
    >>> from liftedilc.scenario.data import write_signal
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> rec = learn(d / "run", d / "e_0.csv")
    >>> rec["k"], rec["u_next"], rec["alarm"]         # u_1 = u_0 + 0.5 e_0
    (0, [0.5, 0.5, 0.5, 0.5, 0.5], False)
    >>> sorted(p.name for p in (d / "run").glob("u_*.csv"))
    ['u_0.csv', 'u_1.csv']
    """
    folder = Path(folder)
    if (folder / "run.json").is_file():
        # A bad error file is refused before the (dense, N x N) rebuild of the law.
        pre = _unseal(folder / "run.json")
        read_signal(error, N=pre["N"], dt=pre["dt"], unit=pre["output_unit"], what="error",
                    channels=pre.get("outputs", 1))
    state = open_run(folder)
    run = state.run
    e = read_signal(error, N=run["N"], dt=run["dt"], unit=run["output_unit"],
                    what="error", channels=run.get("outputs", 1))
    e_hash = _sha(e.tobytes())
    if state.trials and state.trials[-1]["error_sha256"] == e_hash:
        withheld = _withheld(folder, state)
        if withheld and accept_mismatch:
            return _release(folder, state)
        if state.recovered:
            return dict(state.trials[-1], duplicate=True)
        if not withheld:        # else: no next input to run, the release is the way on
            raise RunError(f"{error} holds the same error as trial {len(state.trials) - 1}; "
                           f"run the next trial with {_input_name(len(state.trials))} first")
    if _withheld(folder, state):
        k = len(state.trials) - 1
        raise RunError(f"trial {k} fired the MODEL MISMATCH alarm and its next input "
                       f"{_input_name(k + 1)} was withheld; release it with liftedilc learn "
                       f"{folder} --error {state.trials[-1]['error_file']} --accept-mismatch, "
                       "or start a new run with a corrected model")
    planned = state.planned_input()
    u = planned
    source = "planned"
    if input_file is not None:
        u = read_signal(input_file, N=run["n_in"], dt=run["dt"], unit=run["input_unit"],
                        what="input", channels=run.get("inputs", 1))
        source = str(input_file) if not np.array_equal(u, planned) else "planned"
    u_next, limited = _limited(np.asarray(state.law.update(u, e), float), run)
    k = state.next_index
    pred = _prediction(state, e, u_next - u)
    rec = {"k": k, "e": e.tolist(), "u": u.tolist(), "u_next": u_next.tolist(),
           "error_file": str(error), "error_sha256": e_hash, "input_source": source,
           "e_norm": float(np.linalg.norm(e)), "du_norm": float(np.linalg.norm(u_next - u)),
           "clipped": limited["active"], "limits": limited, "prediction": pred,
           "alarm": pred["alarm"], "withheld": bool(pred["alarm"] and not accept_mismatch)}
    name = _trial_name(k)
    try:
        write_once(folder / "trials" / name, _sealed(rec))
    except FileExistsError:
        raise RunError(f"{folder}/trials/{name} appeared while recording (another learn "
                       "running?); nothing was changed") from None
    _commit(folder, _journal(folder), name, rec)
    return dict(rec, duplicate=False)


def trial_text(rec: dict, run: dict, folder: Path) -> str:
    """What ``learn`` prints for a recorded trial.

    Parameters
    ----------
    rec : dict
        The trial record (:func:`learn`).
    run : dict
        ``run.json``'s body.
    folder : Path
        The run folder (the next input's path is printed).

    Returns
    -------
    str
        The error norm, the certified prediction, limits and the next input, one per line.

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
    >>> from liftedilc.scenario.trials import init_run, learn
    >>> run = init_run(d / "lag.toml", d / "run")
    >>> from liftedilc.scenario.data import write_signal
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> rec = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.trials import trial_text
    >>> print(trial_text(rec, run, d / "run"))
    trial 0: ||e_k||_2 = 2.23607 1
      ||e_k||_2 = 2.23607 1: first trial, the prediction starts with the next one
      next input: .../run/u_1.csv
    """
    p, unit = rec["prediction"], run["output_unit"] if run["space"] == "error" \
        else run["input_unit"]
    head = f"trial {rec['k']}: ||e_k||_2 = {rec['e_norm']:.6g} {run['output_unit']}"
    if rec.get("duplicate"):
        head += " (already recorded before an interruption; nothing new was computed)"
    lines = [head]
    if p.get("no_reset"):
        nr = run.get("noreset") or {}
        proven = (f" (the no-reset certificate: {nr['verdict']}, ||M||_W <= "
                  f"{nr['bound']:.6g} in a weighted norm of the carried state and "
                  f"{'the error' if run['space'] == 'error' else 'the input'})"
                  if "verdict" in nr else "")
        lines.append(f"  {p['quantity']} = {p['measured']:.6g} {unit}: no per-trial "
                     "prediction and no mismatch alarm: the machine does not reset "
                     f"([trial] reset = false){proven}; the carried state is not measured, "
                     "so nothing proven bounds ||e_k|| by ||e_k-1||")
    elif p["bound"] is None:
        lines.append(f"  {p['quantity']} = {p['measured']:.6g} {unit}: first trial, the "
                     "prediction starts with the next one")
    else:
        lines.append(f"  {p['quantity']} = {p['measured']:.6g} {unit}; certificate predicts "
                     f"<= ||T||_2 x previous = {p['bound']:.6g} (alarm above "
                     f"{p['allowed']:.6g}, tolerance {run['tolerance']:g} + noise); "
                     f"<= ||T||_2^k x first = {p['cumulative']:.6g} without noise")
    if rec["clipped"] and run.get("du_max") is None:
        lines.append(f"  u_k+1 clipped to +-{run['u_max']:g} {run['input_unit']} ([limits]; "
                     "the certificate assumes no clipping)")
    elif rec["clipped"]:
        box = "" if run["u_max"] is None else f"|u| <= {run['u_max']:g} {run['input_unit']}, "
        lines.append(f"  u_k+1 projected onto [limits] ({box}|du| <= {run['du_max']:g} "
                     f"{run['input_unit']}/sample; moved by {rec['limits']['distance']:.6g}, "
                     f"{rec['limits']['status']}); the certificate assumes no limits")
    if rec.get("withheld") and not rec.get("released"):
        lines.append(f"  next input WITHHELD: {_input_name(rec['k'] + 1)} was not written "
                     "(model mismatch); --accept-mismatch releases it")
    else:
        lines.append(f"  next input: {folder / _input_name(rec['k'] + 1)}"
                     + (" (released after the mismatch alarm)" if rec.get("released") else ""))
    return "\n".join(lines)


def alarm_text(rec: dict) -> str:
    """The MODEL MISMATCH warning of a trial whose data contradict the prediction.

    Parameters
    ----------
    rec : dict
        The trial record (:func:`learn`), with a ``prediction`` that has a bound.

    Returns
    -------
    str
        The warning: the measured quantity, the prediction and the alarm level.

    Examples
    --------
    >>> from liftedilc.scenario.trials import alarm_text
    >>> rec = {"k": 3, "withheld": True, "prediction": {
    ...     "quantity": "||e_k||_2", "measured": 2.0, "bound": 1.0, "allowed": 1.1}}
    >>> print(alarm_text(rec)[:76])
    WARNING: MODEL MISMATCH at trial 3: ||e_k||_2 = 2 exceeds the certified pred
    """
    p = rec["prediction"]
    return (f"WARNING: MODEL MISMATCH at trial {rec['k']}: {p['quantity']} = "
            f"{p['measured']:.6g} exceeds the certified prediction {p['bound']:.6g} (alarm "
            f"level {p['allowed']:.6g}). The machine does not behave like the design model; "
            "the certificate says nothing about it. Flagged in the history"
            + ("; the next input is withheld (--accept-mismatch releases it)."
               if rec.get("withheld") else "."))


def print_trial(rec: dict, state_folder: Path) -> int:
    """Print a trial (stdout) and its alarm (stderr); exit status 1 on an alarm.

    Parameters
    ----------
    rec : dict
        The trial record (:func:`learn`).
    state_folder : Path
        The run folder.

    Returns
    -------
    int
        The exit status: 1 on an alarm that was not released, else 0.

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
    >>> from liftedilc.scenario.trials import init_run, learn
    >>> run = init_run(d / "lag.toml", d / "run")
    >>> from liftedilc.scenario.data import write_signal
    >>> e_0 = write_signal(0.01, dt=0.01, values=[1.0] * 5, name="e", unit="1")
    >>> _ = (d / "e_0.csv").write_text(e_0)
    >>> rec = learn(d / "run", d / "e_0.csv")
    >>> from liftedilc.scenario.trials import print_trial
    >>> print_trial(rec, d / "run")
    trial 0: ||e_k||_2 = 2.23607 1
    ...
    0
    """
    run = _unseal(state_folder / "run.json")
    print(trial_text(rec, run, state_folder))
    if rec["alarm"] and not rec.get("released"):
        print(alarm_text(rec), file=sys.stderr)
        return 1
    return 0


__all__ = ["RUN_SCHEMA", "RunError", "RunDesign", "RunState", "init_run", "init_prebuilt",
           "reference_start", "portable_scenario",
           "refuse_existing_run", "open_run", "learn",
           "write_once", "replace_atomically", "trial_text", "alarm_text", "print_trial"]
