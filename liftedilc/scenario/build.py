"""From a checked generic scenario to lifted operators, a learning law and its certificate.

The map the learning law acts on is the plant itself (no ``[loop]``) or the inner closed
loop from the setpoint to the output (:func:`liftedilc.loops.inner_loop`: the ILC input is
added to the setpoint). It is lifted over the law's input window
(:func:`liftedilc.lifting.lift`, relative-degree shift detected, or the Markov parameters of
a measured impulse response used directly), the law gives its trial map through the
:class:`~liftedilc.laws.LearningLaw` interface, and :func:`liftedilc.certify` decides.
A measured FRF and the ``[uncertainty]`` table feed :func:`liftedilc.robust.robust_condition`
(at the measured frequencies only: no claim between them, ``docs/theory``).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from liftedilc.certification import Certificate, certify
from liftedilc.certification.tolerances import DENSE_AUTO_MAX_N, DENSE_DECIDE_MAX_N
from liftedilc.errors import DimensionError, LiftedILCError, ScenarioError
from liftedilc.laws import (
    ArimotoLaw,
    FIRLaw,
    NormOptimalLaw,
    QFilteredLaw,
    current_iteration_law,
    input_length,
    p_type,
    pd_type,
)
from liftedilc.laws.filters import q_forward_filter
from liftedilc.lifting import lift
from liftedilc.loops import inner_loop
from liftedilc.operators import CausalToeplitz, as_operator
from liftedilc.scenario.data import read_frf, read_impulse, read_signal
from liftedilc.scenario.mimo import (
    channel_values,
    delayed,
    gain,
    is_mimo,
    refuse_siso_lists,
    refuse_unsupported,
    tf_matrix,
)
from liftedilc.scenario.schema import GenericScenario, SystemSpec
from liftedilc.uncertainty import (
    SENSOR_GAIN_CELLS,
    FRFData,
    InputDelay,
    MultiplicativeWeight,
    ParametricSet,
    SensorGain,
)


def system(spec: SystemSpec, dt_default: float | None = None):
    """The python-control system of a ``tf`` / ``zpk`` / ``ss`` spec (its own ``dt`` or none).

    Parameters
    ----------
    spec : SystemSpec
        The model as written in the file.
    dt_default : float, optional
        Sample time [s] used when ``spec`` has none (default: continuous).

    Returns
    -------
    control.TransferFunction or control.StateSpace
        The system (a MIMO ``tf`` gives a transfer-function matrix), discrete when a
        sample time is known, else continuous (``dt = 0``).

    Raises
    ------
    ValueError
        From python-control for coefficients it cannot build a system from (the schema
        has checked shapes and finiteness).

    Examples
    --------
    >>> from liftedilc.scenario.schema import SystemSpec
    >>> from liftedilc.scenario.build import system
    >>> float(system(SystemSpec("zpk", {"zeros": [], "poles": [-1.0], "gain": 2.0})).dcgain())
    2.0
    """
    d = spec.data
    dt = spec.dt if spec.dt is not None else dt_default
    dt = 0 if dt is None else dt
    if spec.form == "tf" and isinstance(d["num"][0], list):
        return tf_matrix(d["num"], d["den"], dt=dt)
    if spec.form == "tf":
        return ct.tf(d["num"], d["den"], dt)
    if spec.form == "zpk":
        return ct.zpk(d["zeros"], d["poles"], d["gain"], dt=dt)
    return ct.ss(d["A"], d["B"], d["C"], d["D"], dt)


@dataclass
class ScenarioModel:
    """Everything a generic scenario builds (see the module docs).

    Made by :func:`build_model`; the fields are those of the attributes below.

    Parameters
    ----------
    scenario : GenericScenario
        The checked scenario.
    G, discrete, law, T, space, shift, reference
        As in Attributes.
    notes : tuple of str
        How the model was built (stored in the certificate).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> from liftedilc.scenario.build import build_model
    >>> model = build_model(sc)
    >>> model.space, model.shift, model.n_in, model.law.name
    ('error', 1, 50, 'P-type')

    Attributes
    ----------
    G : operator
        The lifted map the law acts on, over the law's input window.
    discrete : control.StateSpace or None
        The discrete system behind ``G`` (``None`` for a measured impulse response).
    law : LearningLaw
        The law of ``[law]`` (bound to ``G`` for norm-optimal ILC).
    T : operator
        The certified trial map: ``T_e`` (error space) for an incremental law, ``T_u``
        (input space, ``u_{k+1} - u_inf = T_u (u_k - u_inf)``) for one that is not (a
        Q-filtered law, norm-optimal ILC with ``wu > 0``).
    space : str
        ``"error"`` or ``"input"``: which map ``T`` is.
    shift : int
        Samples from the input window to the error window (relative degree).
    reference : ndarray
        The reference on the error window (``N`` samples, output unit).
    """

    scenario: GenericScenario
    G: object
    discrete: object
    law: object
    T: object
    space: str
    shift: int
    reference: np.ndarray
    notes: tuple[str, ...]

    @property
    def n_in(self) -> int:
        """Samples of the law's input window (``input_length(law)``)."""
        return input_length(self.law)


def _wrap(sc: GenericScenario, what: str, exc: Exception) -> ScenarioError:
    return ScenarioError(f"{sc.source}: {what}: {' '.join(str(exc).split())}")


def _shape(system) -> str:
    return f"{system.noutputs} x {system.ninputs}"


def discrete_map(sc: GenericScenario) -> ct.StateSpace:
    """The discrete map the ILC acts on: the plant (ZOH) or the closed loop ``rho -> y``.

    A ``p x m`` plant (SISO: ``1 x 1``) is sampled with ZOH at the trial's ``dt``; with a
    ``[loop]`` (an ``m x p`` controller ``v = K (rho - y) + w``, a continuous one by
    Tustin) the ILC input is added to the setpoint ``rho`` and the map is the ``p x p``
    closed loop of :func:`liftedilc.loops.inner_loop`.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[plant]``, ``[loop]``, ``dt`` and file name).

    Returns
    -------
    control.StateSpace
        The discrete plant, or the closed loop ``rho -> y``.

    Raises
    ------
    ScenarioError
        When the plant's own ``dt`` differs from the trial's.
    DimensionError
        When the controller is not ``m x p`` for the ``p x m`` plant.
    UnstableLoopError
        When the closed loop is unstable (its poles are named).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import discrete_map
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01},
    ...                     "loop": {"A": [[0.0]], "B": [[1.0]], "C": [[1.0], [2.0]],
    ...                              "D": [[0.0], [0.0]]}})
    >>> discrete_map(sc)                             # two controller outputs, one input
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: <dict>: [loop] controller is 2 x 1 (outputs x inputs); ...
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01},
    ...                     "loop": {"num": [0.4], "den": [1.0], "dt": 0.01}})
    >>> [round(float(z.real), 12) for z in discrete_map(sc).poles()]    # z = 0.5 - 0.4
    [0.1]
    """
    plant = system(sc.plant)
    if plant.dt not in (0, None) and abs(plant.dt - sc.dt) > 1e-12 * sc.dt:
        raise ScenarioError(f"{sc.source}: [plant] dt = {plant.dt!r} differs from [trial] dt "
                            f"= {sc.dt!r}")
    if sc.loop is None:
        return ct.c2d(ct.ss(plant), sc.dt, "zoh") if plant.dt == 0 else ct.ss(plant)
    controller = system(sc.loop)
    p, m = plant.noutputs, plant.ninputs
    if (controller.noutputs, controller.ninputs) != (m, p):
        raise DimensionError(
            f"{sc.source}: [loop] controller is {_shape(controller)} (outputs x inputs); "
            f"the loop v = K (rho - y) around the {p} x {m} plant needs a {m} x {p} "
            f"controller (from the {p} outputs to the {m} inputs)")
    loop = inner_loop(ct.ss(plant), controller, dt=sc.dt).system
    return loop[0, 0] if p == 1 else loop[:p, :p]


def learning_law(sc: GenericScenario, p: int = 1, m: int = 1):
    """The law of ``[law]`` for a ``p x m`` map (a norm-optimal law is bound to it later).

    Gains are ``m x p`` matrices; a number ``s`` is ``s I`` for a square map, and for the
    ``1 x 1`` (SISO) map the number itself (a scalar law).

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[law]``, ``N`` and ``dt``).
    p, m : int
        Outputs and inputs of the map the law acts on (default ``1 x 1``).

    Returns
    -------
    LearningLaw
        An Arimoto (P, PD), FIR, current-iteration, Q-filtered (``1 x 1`` only, see
        :func:`~liftedilc.scenario.mimo.refuse_unsupported`) or norm-optimal law.

    Raises
    ------
    DimensionError
        When a gain has the wrong shape, a number is given for a non-square map, or the
        taps of a multichannel FIR law are numbers instead of matrices.
    ScenarioError
        When the Q-filter's cutoff or notches are not below the Nyquist frequency.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import learning_law
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01}})
    >>> learning_law(sc).name, learning_law(sc, 2, 2).name
    ('P-type', 'P-type (matrix gain)')
    >>> learning_law(sc, 2, 3)
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: <dict>: [law] kp = 0.5: a number means 0.5 I, but ...
    """
    L, N, dt = sc.law, sc.N, sc.dt
    kind, lead = L["type"], L.get("lead", 0)
    siso = p == m == 1

    def g(key: str, rows: int = m, cols: int = p, default=None):
        return gain(L.get(key, default), rows, cols, key, sc)

    if kind == "p":
        return ArimotoLaw(p_type(g("kp"), N, lead=lead),
                          label="P-type" + ("" if siso else " (matrix gain)"))
    if kind == "pd":
        return ArimotoLaw(pd_type(g("kp"), g("kd"), N, dt=dt, lead=lead),
                          label="PD-type" + ("" if siso else " (matrix gains)"))
    if kind == "current-iteration":
        P = None if L.get("P") is None else g("P")
        # A matrix Q is a static gain (p_type); a 2-D array would be a lifted operator.
        return current_iteration_law(P, g("Q") if siso else p_type(g("Q"), N), N, dt=dt)
    if kind == "fir":
        window = L.get("window", "pre-actuated")
        if siso:
            return FIRLaw(L["taps"], lead, N, window)
        taps = L["taps"]
        if not taps or not isinstance(taps[0], list):
            raise DimensionError(f"{sc.source}: [law] taps: a MIMO FIR law takes a list of "
                                 f"{m} x {p} matrices (taps[j] = L_(j - lead)), got numbers")
        return FIRLaw(np.stack([gain(x, m, p, f"taps[{j}]", sc) for j, x in enumerate(taps)]),
                      lead, N, window, label="FIR (matrix taps)")
    if kind == "q-filtered":
        return QFilteredLaw(L["taps"], lead, N, Q=q_system(sc),
                            zero_phase=L.get("zero_phase", False), label="Q-filtered")
    return NormOptimalLaw(we=g("we", p, p, 1.0), wdu=g("wdu", m, m, 1e-3),
                          wu=g("wu", m, m, 0.0))


def q_system(sc: GenericScenario):
    """The Q-filter of a q-filtered law: a Butterworth low-pass at ``q_cutoff`` Hz.

    With ``[law] q_notches`` (``[[frequency, width], ...]`` Hz) the notches of
    :func:`liftedilc.laws.filters.notch_section` are in series with it.

    Parameters
    ----------
    sc : GenericScenario
        A scenario whose ``[law]`` has ``q_cutoff`` [Hz] (and optionally ``q_order``,
        default 1, and ``q_notches``).

    Returns
    -------
    control.TransferFunction
        The discrete Butterworth filter at the trial's sample time.

    Raises
    ------
    ScenarioError
        When ``q_cutoff`` is not below the Nyquist frequency ``0.5 / dt``.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import q_system
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "q-filtered", "taps": [0.5], "q_cutoff": 10.0},
    ...                     "trial": {"N": 50, "dt": 0.01}})
    >>> Q = q_system(sc)
    >>> Q.dt, round(float(Q.dcgain()), 12)
    (0.01, 1.0)
    """
    fc, order = sc.law["q_cutoff"], sc.law.get("q_order", 1)
    if not fc < 0.5 / sc.dt:
        raise ScenarioError(f"{sc.source}: [law] q_cutoff = {fc!r} Hz must be below the "
                            f"Nyquist frequency {0.5 / sc.dt:g} Hz")
    notches = [tuple(n) for n in sc.law.get("q_notches", ())]
    if any(not f < 0.5 / sc.dt for f, _ in notches):
        raise ScenarioError(f"{sc.source}: [law] q_notches = {sc.law['q_notches']!r}: every "
                            f"notch must lie below the Nyquist frequency {0.5 / sc.dt:g} Hz")
    # Butterworth times the notches: the one construction the synthesis also uses.
    return q_forward_filter(order, fc, notches, dt=sc.dt)


def _impulse_operator(sc: GenericScenario, n_in: int):
    h, dt = read_impulse(sc.impulse, sc.units[1] + "/" + sc.units[0]
                         if sc.units != ("1", "1") else "1")
    if abs(dt - sc.dt) > 1e-6 * sc.dt:
        raise ScenarioError(f"impulse response file {sc.impulse}: sample time {dt:.9g} s, "
                            f"[trial] dt = {sc.dt:.9g} s")
    shift = sc.shift
    if shift is None:
        nz = np.flatnonzero(h)
        if nz.size == 0:
            raise ScenarioError(f"impulse response file {sc.impulse}: all samples are zero")
        shift = int(nz[0])
    if h.size < shift + n_in:
        raise ScenarioError(f"impulse response file {sc.impulse}: {h.size} samples, the trial "
                            f"needs shift + samples = {shift} + {n_in}")
    return CausalToeplitz(h[shift:shift + n_in]), shift


def reference(sc: GenericScenario, shift: int, p: int = 1) -> np.ndarray:
    """The reference on the error window, samples ``shift .. shift + N - 1``.

    For ``p`` outputs it is stacked time-major (``N p`` samples ``[r_1(0), ..., r_p(0),
    r_1(1), ...]``); amplitude, frequency [Hz] and start [s] are a number or one value per
    output, and a CSV file has one value column per output.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[reference]``: step, harmonic or a CSV file).
    shift : int
        Samples from the input window to the error window (the relative degree).
    p : int
        Output channels (default 1).

    Returns
    -------
    ndarray, shape (N p,)
        The reference, output unit.

    Raises
    ------
    DimensionError
        When a per-channel list does not have ``p`` values.
    ScenarioError
        When a CSV reference cannot be read or does not fit the trial (:func:`read_signal`).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import reference
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 4, "dt": 0.01},
    ...                     "reference": {"type": "step", "amplitude": 2.0, "start": 0.02}})
    >>> reference(sc, 1)
    array([0., 2., 2., 2.])
    >>> reference(sc, 1, 2)[:4]                     # two outputs, time-major
    array([0., 0., 2., 2.])
    """
    ref = sc.reference
    if ref["type"] == "csv":
        return read_signal(ref["file"], N=sc.N, dt=sc.dt, unit=sc.units[1], what="reference",
                           channels=p)
    t = (sc.dt * (shift + np.arange(sc.N)))[:, None]
    amp = channel_values(ref["amplitude"], p, "amplitude", sc)
    if ref["type"] == "harmonic":
        f = channel_values(ref["frequency"], p, "frequency", sc)
        nyquist = 0.5 / sc.dt
        if np.any(f >= nyquist):
            # Sampled at dt it would be an alias of a lower frequency, not this reference.
            raise ScenarioError(f"{sc.source}: [reference] frequency = "
                                f"{float(np.max(f)):g} Hz is at or above the Nyquist "
                                f"frequency 1/(2 dt) = {nyquist:g} Hz of [trial] dt = "
                                f"{sc.dt:g} s")
        return (amp * np.sin(2 * np.pi * f * t)).ravel()
    start = channel_values(ref["start"], p, "start", sc)
    return (amp * (t >= start)).ravel()


def build_model(sc: GenericScenario) -> ScenarioModel:
    """Lift, build the law, take its trial map (see the module docs).

    Parameters
    ----------
    sc : GenericScenario
        The checked scenario (:func:`~liftedilc.scenario.schema.load_generic`).

    Returns
    -------
    ScenarioModel
        The lifted map, the law, the certified trial map and the reference.

    Raises
    ------
    ScenarioError
        Naming the file and what cannot be built (an unstable loop, an impulse response
        that does not fit, a sample time that differs ...).
    DimensionError
        When the operators' sizes do not fit together.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> from liftedilc.scenario.build import build_model
    >>> model = build_model(sc)
    >>> model.T.N, model.space, model.notes[0]
    (50, 'error', 'plant lifted over 50 samples, shift 1')
    """
    if sc.impulse is not None and sc.loop is not None:
        raise ScenarioError(f"{sc.source}: [loop] needs a model plant (num/den, zeros/poles/"
                            "gain or A/B/C/D); a measured impulse response is already the map "
                            "the ILC acts on")
    try:
        plant = None if sc.plant is None else system(sc.plant)
        # A multichannel plant has no frequency check (yet); a SISO one no matrices.
        (refuse_unsupported if plant is not None and is_mimo(plant) else refuse_siso_lists)(sc)
        disc = None if plant is None else discrete_map(sc)
        p, m = (1, 1) if disc is None else (disc.noutputs, disc.ninputs)
        law = learning_law(sc, p, m)
        n_in = input_length(law) if not isinstance(law, NormOptimalLaw) else sc.N
        if disc is None:
            G, shift = _impulse_operator(sc, n_in)
        else:
            G = lift(disc, n_in, shift=sc.shift)
            shift = int(G.shift)
        law, T, space = _certified_map(law, G)
        block = "" if p == m == 1 else f"{p} x {m} "
        notes = (f"{block}plant lifted{' time-major' if block else ''} over {n_in} samples, "
                 f"shift {shift}", f"certified map: {space} space "
                 f"({'block trial map, ' if block else ''}{_RECURSION[space]})")
        return ScenarioModel(sc, G, disc, law, T, space, shift, reference(sc, shift, p), notes)
    except (ScenarioError, DimensionError):
        raise
    except (LiftedILCError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise _wrap(sc, "the scenario cannot be built", exc) from exc


_RECURSION = {"error": "e_k+1 = T e_k", "input": "u_k+1 - u_inf = T (u_k - u_inf)"}


def _certified_map(law, G):
    """``(law, T, space)``: the law bound to ``G`` and the trial map that is certified.

    The error-space map when the law is incremental (``e_k+1 = T e_k``), else the
    input-space one (a Q-filtered law contracts towards its fixed point ``u_inf``).
    """
    if isinstance(law, NormOptimalLaw):
        law = law.for_plant(G)
    maps = law.trial_maps(G)
    space = "error" if maps.incremental and maps.error is not None else "input"
    return law, (maps.error if space == "error" else maps.input), space


#: Largest matrix-free trial map without record data that is made dense so that its
#: certificate stores it: certify's own dense limit (one limit for certify, synthesize,
#: init and the report).
STORE_DENSE_MAX_N = DENSE_AUTO_MAX_N


def certify_model(model: ScenarioModel) -> Certificate:
    """:func:`liftedilc.certify` on the model's trial map, labelled with the scenario.

    The map goes to :func:`~liftedilc.certify` as it is, with certify's own method choice
    (the dense SVD up to :data:`~liftedilc.certification.tolerances.DENSE_AUTO_MAX_N`,
    the structured bound of a Q-filtered map at any N, the frequency bound of a Toeplitz
    map): ``certify``, ``synthesize``, ``init`` and the report all come here. A structured
    map stores what regenerates it (``liftedilc verify`` re-checks it stand-alone); only a
    matrix-free map without record data (a Q-filter given as a matrix) that fits
    :data:`STORE_DENSE_MAX_N` is made dense first, so that its certificate stores it.
    An inconclusive certificate says why and what would decide it (its notes).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario (:func:`build_model`).

    Returns
    -------
    Certificate
        Labelled ``"<name>: <law>"``, with the scenario file and the model's notes.

    Raises
    ------
    CertificateError
        From :func:`~liftedilc.certification.certify` (a self-contradictory certificate,
        never issued).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> from liftedilc.scenario.build import build_model, certify_model
    >>> cert = certify_model(build_model(sc))
    >>> cert.verdict, cert.label
    ('monotonic', '<dict>: P-type')
    """
    sc = model.scenario
    op = as_operator(model.T)
    T, notes = model.T, list(model.notes)
    if op.record_data() is None and op.shape[0] <= STORE_DENSE_MAX_N:
        T = op.to_dense()
        notes.append("matrix-free trial map made dense (stored for liftedilc verify)")
    # Every bound (evidence="all"): the report states the N-independent bound too where
    # the dense bound alone would decide.
    # A norm-optimal law's map is a formed matrix: its certificate must hold the exact
    # map's norm too (certify_norm_optimal), where an enclosure of it is proven.
    exact = (model.law.norm_enclosure(model.G, space=model.space)
             if isinstance(model.law, NormOptimalLaw) else None)
    if isinstance(model.law, NormOptimalLaw) and exact is None:
        notes.append("the bracket is of the formed matrix only: no enclosure of the "
                     "norm-optimal law's exact map is proven (matrix weights), so the "
                     "matrix's construction error is in no allowance")
    label, notes = f"{sc.name}: {model.law.name}", (f"scenario {sc.source}", *notes)
    cert = certify(T, label=label, notes=notes, evidence="all", exact_norm=exact)
    if (cert.verdict == "inconclusive" and cert.norm.get("dense") is None
            and op.shape[0] <= DENSE_DECIDE_MAX_N):
        # As synthesize's acceptance decides it: the same map, the dense bound added.
        cert = certify(T, label=label, evidence="all", dense=True, exact_norm=exact, notes=(
            *notes, f"the structured/frequency bound was inconclusive: the dense SVD was "
            f"computed (N = {op.shape[0]} <= DENSE_DECIDE_MAX_N = {DENSE_DECIDE_MAX_N})"))
    if cert.verdict == "inconclusive":
        cert = cert.with_notes(_deciding_note(cert, op.shape[0],
                                              isinstance(model.law, NormOptimalLaw)))
    return cert


def _deciding_note(cert: Certificate, N: int, norm_optimal: bool = False) -> str:
    """What would decide an inconclusive certificate of a scenario."""
    norm = cert.norm
    why = (f"inconclusive: the witness {norm['lower']:.6g} and the rigorous upper bound "
           f"{norm['upper']:.6g} ({norm['upper_method']}) straddle 1")
    if norm.get("dense") is not None and norm_optimal:
        # ||T_e|| = wdu / (we s_min(G)^2 + wdu): only the weights' ratio moves it from 1.
        return (why + "; the dense SVD was computed, so the norm is 1 to within rounding: "
                "we s_min(G)^2 is below the rounding of wdu; a larger we / wdu (or wu > 0, "
                "certified in the input space) decides")
    if norm.get("dense") is not None:
        return (why + "; the dense SVD was computed, so the norm is 1 to within rounding: "
                "a design with more margin (smaller learning gain, lower Q cutoff) decides")
    return (why + f"; decisive: the dense SVD of the {N} x {N} map (Python: liftedilc."
            f"certify(model.T, dense=True), O(N^3): about {30 * (N / 4000) ** 3:.2g} s on a "
            "2-core machine), or a design with more margin (a smaller lead or learning "
            "gain, a lower Q cutoff)")


def delay_certificates(model: ScenarioModel) -> dict[int, Certificate]:
    """A MIMO scenario's ``[uncertainty] delay``: the law on the plant delayed by ``d``.

    For ``d = 1 .. delay`` the map the law acts on gets ``d`` more samples of delay on every
    input; it is lifted with the nominal shift (the law's error alignment does not know
    the delay) and the law's block trial map on it is certified exactly at ``N`` (no
    frequency sampling). Empty for SISO (the frequency check covers delays there).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.

    Returns
    -------
    dict of int to Certificate
        The certificate of each extra delay ``d`` [samples].

    Raises
    ------
    ScenarioError
        When a delayed trial map cannot be built.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> from liftedilc.scenario.build import build_model, delay_certificates
    >>> delay_certificates(build_model(sc))          # SISO: the frequency check covers it
    {}
    """
    sc, out = model.scenario, {}
    if model.discrete is None or not is_mimo(model.discrete):
        return out
    for d in range(1, sc.uncertainty.get("delay", 0) + 1):
        try:
            G = lift(delayed(model.discrete, d), model.n_in, shift=model.shift)
            maps = model.law.trial_maps(G)
        except (LiftedILCError, ValueError, ArithmeticError) as exc:
            raise _wrap(sc, f"the trial map with {d} sample(s) of input delay cannot be "
                        "built", exc) from exc
        space = "error" if maps.incremental and maps.error is not None else "input"
        T = maps.error if space == "error" else maps.input
        out[d] = certify_model(ScenarioModel(
            sc, G, None, model.law, T, space, model.shift, model.reference,
            (*model.notes, f"plant with {d} extra sample(s) of input delay "
             "([uncertainty] delay)")))
    return out


def _fir_of(model: ScenarioModel):
    """``(Q, L)`` of the law for the frequency-domain check, or the reason there is none."""
    law, sc = model.law, model.scenario
    if isinstance(law, ArimotoLaw) and law.L.is_toeplitz:
        return 1.0, law.L.toeplitz_taps()
    if isinstance(law, FIRLaw):
        return 1.0, (list(law.taps), law.lead)
    if isinstance(law, QFilteredLaw):
        q = q_system(sc)
        return (q * q if sc.law.get("zero_phase") else q), (list(law.taps), law.lead)
    return None, f"the {law.name} law is not an FIR filter (frequency check not defined)"


def uncertainty_models(model: ScenarioModel) -> list:
    """The ``[uncertainty]`` table and the measured FRF as :mod:`liftedilc.uncertainty`.

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.

    Returns
    -------
    list
        :class:`~liftedilc.uncertainty.InputDelay`,
        :class:`~liftedilc.uncertainty.MultiplicativeWeight`,
        :class:`~liftedilc.uncertainty.ParametricSet` (also the vertices of a parameter
        ``box`` with their disks, :mod:`liftedilc.scenario.parambox`),
        :class:`~liftedilc.uncertainty.SensorGain` and
        :class:`~liftedilc.uncertainty.FRFData`, those the scenario names.

    Raises
    ------
    ScenarioError
        When the FRF file cannot be read or does not fit (:func:`read_frf`).
    UnstableLoopError
        When a ``box`` vertex's loop is unstable or a cell is not proven stable.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> from liftedilc.scenario.build import build_model, uncertainty_models
    >>> [u.kind for u in uncertainty_models(build_model(sc))]
    ['delay']
    """
    sc, out = model.scenario, []
    u = sc.uncertainty
    if u.get("delay"):
        out.append(InputDelay(u["delay"]))
    weight = None
    if "weight" in u:
        weight = MultiplicativeWeight(system(u["weight"]), dt=sc.dt)
        out.append(weight)
    if "box" in u:
        from liftedilc.scenario.parambox import box_uncertainty

        # The grid vertices with their interpolation disks: proven over the whole box.
        try:
            out.append(box_uncertainty(sc, weight, None if sc.loop is None
                                       else system(sc.loop)))
        except (LiftedILCError, ValueError, ArithmeticError) as exc:
            raise _wrap(sc, "[uncertainty] box", exc) from exc
    if "mode" in u:
        from liftedilc.scenario.modeproof import mode_members

        # Sampled modes, exact members (the band itself: the mode proof, modeproof.py).
        try:
            out.append(mode_members(sc, *mode_systems(sc)))
        except (LiftedILCError, ValueError, ArithmeticError) as exc:
            raise _wrap(sc, f"[uncertainty] mode ({u['mode'].describe()})", exc) from exc
    if "members" in u:
        out.append(ParametricSet([system(m) for m in u["members"]], dt=sc.dt))
    if "sensor_gain" in u:
        # With a [loop] the ILC plant is the loop: the gain acts in it and on the error.
        out.append(SensorGain(*u["sensor_gain"], cells=u.get("sensor_cells",
                                                              SENSOR_GAIN_CELLS),
                              closed_loop=sc.loop is not None))
    if sc.frf is not None:
        unit = "1" if sc.units == ("1", "1") else f"{sc.units[1]}/{sc.units[0]}"
        om, resp, rad = read_frf(sc.frf, dt=sc.dt, unit=unit, radius=u.get("frf_radius"))
        out.append(FRFData(om, resp, rad, name=f"measured FRF {sc.frf.name}"))
    return out


def mode_systems(sc: GenericScenario) -> tuple:
    """``(plant, controller)`` of a scenario with ``[uncertainty] mode``.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (a continuous SISO model plant).

    Returns
    -------
    plant : control.StateSpace
        The rigid continuous plant.
    controller : control system or None
        The ``[loop]`` controller (continuous, Tustin at ``[trial] dt``), or ``None``.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import mode_systems
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, 1.0]},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01}})
    >>> plant, ctrl = mode_systems(sc)
    >>> plant.nstates, ctrl is None
    (1, True)
    """
    return ct.ss(system(sc.plant)), None if sc.loop is None else system(sc.loop)


def mode_section(model: ScenarioModel) -> dict | None:
    """The ``[uncertainty] mode`` proof of a built scenario's own law (``certify``).

    Parameters
    ----------
    model : ScenarioModel
        The built scenario.

    Returns
    -------
    dict or None
        :func:`~liftedilc.scenario.modeproof.mode_summary` of
        :func:`~liftedilc.scenario.modeproof.mode_proof` on the law's ``Q`` and ``L`` (the
        ``mode`` section of ``robust-check.json``); ``None`` without a mode.

    Raises
    ------
    ScenarioError
        When the law is not an FIR filter (the condition is not defined), when some mode
        of the set may make the loop unstable, or the plant or controller do not fit the
        proof (:func:`~liftedilc.scenario.modeproof.mode_proof`).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import build_model, mode_section
    >>> sc = parse_generic({"plant": {"num": [314.0], "den": [1.0, 314.0]},
    ...                     "loop": {"num": [5.0], "den": [1.0]},
    ...                     "uncertainty": {"mode": {"band_hz": [400.0, 500.0],
    ...                                              "zeta_min": 0.05, "grid": 16384,
    ...                                              "participation": [0.0, 0.1]}},
    ...                     "law": {"type": "q-filtered", "taps": [0.3], "lead": 1,
    ...                             "q_cutoff": 1000.0, "q_order": 2, "zero_phase": True},
    ...                     "trial": {"N": 50, "dt": 1e-4}})
    >>> mode_section(build_model(sc))["claim"][:26]
    'proven over every mode of '
    """
    from liftedilc.scenario.modeproof import mode_proof, mode_summary

    sc = model.scenario
    if "mode" not in sc.uncertainty:
        return None
    Q, L = _fir_of(model)
    if Q is None:
        raise ScenarioError(f"{sc.source}: [uncertainty] mode: {L}; the mode proof needs an "
                            "FIR law (p, pd, fir or q-filtered)")
    return mode_summary(sc, mode_proof(sc, Q, L, *mode_systems(sc)))


def frequency_check(model: ScenarioModel):
    """``robust_condition`` over the uncertainty and the FRF, ``None`` if nothing to check.

    Parameters
    ----------
    model : ScenarioModel
        The built scenario (SISO, a model plant and an FIR law).

    Returns
    -------
    check : RobustCheck or None
        :func:`~liftedilc.robust.robust_condition` of the law over the uncertainty models
        (:func:`uncertainty_models`).
    reason : str
        Why there is no check (empty when there is one).

    Raises
    ------
    ScenarioError
        When the check cannot be computed.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.01},
    ...                     "uncertainty": {"delay": 1}})
    >>> from liftedilc.scenario.build import build_model, frequency_check
    >>> check, why = frequency_check(build_model(sc))
    >>> check.worst.label, round(check.upper, 4), why     # one sample late: above 1
    ('nominal, delay 1', 1.3333, '')
    """
    from liftedilc.robust import robust_condition

    if model.discrete is not None and is_mimo(model.discrete):
        return None, ("the frequency check is SISO only (a MIMO scenario certifies the block "
                      "trial map)")
    unc = uncertainty_models(model)
    if not unc:
        return None, "no [uncertainty] and no measured FRF"
    if model.discrete is None:
        return None, "the frequency check needs a model plant (not an impulse response)"
    Q, L = _fir_of(model)
    if Q is None:
        return None, L
    try:
        return robust_condition(model.discrete, Q, L, unc, margins=False), ""
    except (LiftedILCError, ValueError, ArithmeticError) as exc:
        raise _wrap(model.scenario, "the frequency check cannot be computed", exc) from exc


__all__ = ["system", "ScenarioModel", "discrete_map", "learning_law", "reference",
           "build_model", "certify_model", "delay_certificates",
           "q_system", "uncertainty_models", "frequency_check", "mode_systems",
           "mode_section"]
