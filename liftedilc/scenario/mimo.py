"""MIMO plants in generic scenario files: the map, the law's matrix gains, the reference.

A ``[plant]`` with ``p`` outputs and ``m`` inputs (``ss`` matrices, or a ``tf`` in
python-control's MIMO form: ``num[i][j]``, ``den[i][j]`` the channel from input ``j`` to
output ``i``) is lifted time-major (:func:`liftedilc.lifting.lift`: block ``(i, j)`` of the
lifted map is the ``p x m`` Markov parameter ``h_{shift+i-j}``; signals are stacked
``[x(0) all channels, x(1) all channels, ...]``, ``docs/theory/mimo.md``). An optional
``[loop]`` is an ``m x p`` controller ``v = K (rho - y) + w``; the ILC input is added to
the setpoint ``rho``, so the law acts on the ``p x p`` closed loop ``rho -> y``. The law's
gains are ``m' x p'`` matrices for the ``p' x m'`` map the law acts on (a number ``s`` is
``s I`` when that map is square). Shapes are checked here, each mismatch one
:class:`~liftedilc.errors.DimensionError` naming the file and both shapes.

Without slycot python-control cannot realize a MIMO transfer-function matrix, so a MIMO
``tf`` is realized channel by channel (:func:`tf_matrix`): exact, but not minimal (a pole
shared by several channels appears once per channel). For the closed loop that matters
when a duplicated pole is unstable or on the unit circle (an integrator in several
channels): its copies are not all controllable through the loop and the loop is then
reported unstable. Give such a plant or controller as ``ss``.
"""

from __future__ import annotations

import control as ct
import numpy as np

from liftedilc.errors import DimensionError, ScenarioError

#: Law types a scenario file supports for a MIMO plant.
MIMO_LAW_TYPES = ("p", "pd", "current-iteration", "norm-optimal", "fir")


def tf_matrix(num, den, *, dt: float = 0) -> ct.StateSpace:
    """A channel-by-channel (block-diagonal) realization of a ``p x m`` transfer matrix.

    Parameters
    ----------
    num, den : nested list
        ``num[i][j]``, ``den[i][j]``: coefficient lists (descending powers) of the channel
        from input ``j`` to output ``i``; a zero numerator is a channel without states.
    dt : float
        Sample time [s] (0: continuous).

    Returns
    -------
    control.StateSpace
        ``p`` outputs, ``m`` inputs; exact, not minimal (module notes).

    Raises
    ------
    ValueError
        From python-control for a channel it cannot realize (an improper one).

    Examples
    --------
    >>> from liftedilc.scenario.mimo import tf_matrix
    >>> G = tf_matrix([[[1.0], [0.5]], [[0.0], [2.0]]], [[[1.0, 1.0], [1.0, 2.0]],
    ...                                                 [[1.0], [1.0, 3.0]]])
    >>> (G.noutputs, G.ninputs, G.nstates)
    (2, 2, 3)
    >>> [round(float(x), 12) for x in G.dcgain().ravel()]
    [1.0, 0.25, 0.0, 0.666666666667]
    """
    p, m = len(num), len(num[0])
    # A zero channel has no states (converting the tf 0/1 would warn about its coefficients).
    parts = [[ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 0.0, dt)
              if not any(num[i][j]) else ct.ss(ct.tf(num[i][j], den[i][j], dt))
              for j in range(m)] for i in range(p)]
    n = sum(s.nstates for row in parts for s in row)
    A, B = np.zeros((n, n)), np.zeros((n, m))
    C, D = np.zeros((p, n)), np.zeros((p, m))
    k = 0
    for i in range(p):
        for j in range(m):
            s, q = parts[i][j], parts[i][j].nstates
            A[k:k + q, k:k + q] = s.A
            B[k:k + q, j:j + 1] = s.B
            C[i:i + 1, k:k + q] = s.C
            D[i, j] = float(np.asarray(s.D).ravel()[0])
            k += q
    return ct.ss(A, B, C, D, dt)


def is_mimo(system) -> bool:
    """More than one input or output.

    Parameters
    ----------
    system : control.LTI
        A python-control system.

    Returns
    -------
    bool
        ``ninputs != 1 or noutputs != 1``.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.scenario.mimo import is_mimo
    >>> is_mimo(ct.tf([1.0], [1.0, 1.0])), is_mimo(ct.ss([[0.0]], [[1.0, 1.0]], [[1.0]], 0))
    (False, True)
    """
    return system.ninputs != 1 or system.noutputs != 1


def refuse_unsupported(sc) -> None:
    """What a MIMO scenario cannot have (yet): one :class:`ScenarioError` naming it.

    Parameters
    ----------
    sc : GenericScenario
        A scenario with a MIMO plant.

    Raises
    ------
    ScenarioError
        For a law type not in :data:`MIMO_LAW_TYPES`, an ``[uncertainty]`` key other than
        ``delay``, or a measured FRF.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.mimo import refuse_unsupported
    >>> I2 = [[1.0, 0.0], [0.0, 1.0]]
    >>> sc = parse_generic({"plant": {"A": I2, "B": I2, "C": I2, "dt": 0.01},
    ...                     "law": {"type": "q-filtered", "taps": [0.5], "q_cutoff": 10.0},
    ...                     "trial": {"N": 3, "dt": 0.01}})
    >>> refuse_unsupported(sc)
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: <dict>: [law] type = 'q-filtered' is not supported ...
    """
    kind = sc.law["type"]
    if kind not in MIMO_LAW_TYPES:
        raise ScenarioError(f"{sc.source}: [law] type = {kind!r} is not supported for a MIMO "
                            "plant in a scenario file; use " + ", ".join(MIMO_LAW_TYPES))
    # An input delay is checked exactly, one block trial map per delay (delay_models).
    given = [f"[uncertainty] {k}" for k in sc.uncertainty if k != "delay"] + (
        ["[plant] frf"] if sc.frf is not None else [])
    if given:
        raise ScenarioError(f"{sc.source}: {', '.join(given)}: the frequency (robust) check "
                            "is SISO only; a MIMO scenario certifies the nominal block trial "
                            "map and, with [uncertainty] delay, one per delay (remove the key)")


def delayed(system: ct.StateSpace, d: int) -> ct.StateSpace:
    """``system`` with ``d`` extra samples of delay on every input (``z^-d I_m`` in series).

    Parameters
    ----------
    system : control.StateSpace
        A discrete system with ``m`` inputs.
    d : int
        Samples of delay (``d >= 0``).

    Returns
    -------
    control.StateSpace
        ``system * z^-d I_m``: ``d m`` more states.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import system
    >>> I2 = [[1.0, 0.0], [0.0, 1.0]]
    >>> sc = parse_generic({"plant": {"A": [[0.5, 0.0], [0.0, 0.5]], "B": I2, "C": I2,
    ...                               "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01},
    ...                     "reference": {"type": "step", "amplitude": [1.0, 2.0]}})
    >>> G = system(sc.plant)                       # 2 x 2, two decoupled lags
    >>> from liftedilc.scenario.mimo import delayed
    >>> G.nstates, delayed(G, 1).nstates
    (2, 4)
    """
    m, dt = system.ninputs, system.dt
    z = ct.ss(np.zeros((m, m)), np.eye(m), np.eye(m), np.zeros((m, m)), dt)
    out = system
    for _ in range(d):
        out = out * z
    return out


def _shape(sys) -> str:
    return f"{sys.noutputs} x {sys.ninputs}"


def discrete_map(sc, plant: ct.StateSpace, controller) -> ct.StateSpace:
    """The discrete map the ILC acts on: the plant (ZOH) or the closed loop ``rho -> y``.

    A continuous controller is discretized with Tustin at the trial's ``dt``.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``dt`` and file name).
    plant : control.StateSpace
        The ``p x m`` plant, continuous (sampled with ZOH) or discrete.
    controller : control.LTI or None
        The ``m x p`` ``[loop]`` controller, or ``None``.

    Returns
    -------
    control.StateSpace
        The discrete plant, or the closed loop ``rho -> y`` (``p x p``).

    Raises
    ------
    DimensionError
        When the controller is not ``m x p`` for the ``p x m`` plant.
    ScenarioError
        When the closed loop is unstable (its largest pole modulus is named).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import system
    >>> I2 = [[1.0, 0.0], [0.0, 1.0]]
    >>> sc = parse_generic({"plant": {"A": [[0.5, 0.0], [0.0, 0.5]], "B": I2, "C": I2,
    ...                               "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01},
    ...                     "reference": {"type": "step", "amplitude": [1.0, 2.0]}})
    >>> G = system(sc.plant)                       # 2 x 2, two decoupled lags
    >>> from liftedilc.scenario.mimo import discrete_map
    >>> discrete_map(sc, G, None) is G             # discrete already, no loop
    True
    >>> import control as ct
    >>> discrete_map(sc, G, ct.tf([1.0], [1.0], 0.01))
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: <dict>: [loop] controller is 1 x 1 (outputs x inputs); ...
    """
    pd = ct.c2d(plant, sc.dt, "zoh") if plant.dt == 0 else plant
    if controller is None:
        return pd
    p, m = plant.noutputs, plant.ninputs
    if (controller.noutputs, controller.ninputs) != (m, p):
        raise DimensionError(
            f"{sc.source}: [loop] controller is {_shape(controller)} (outputs x inputs); "
            f"the loop v = K (rho - y) around the {p} x {m} plant needs a {m} x {p} "
            f"controller (from the {p} outputs to the {m} inputs)")
    kd = ct.c2d(controller, sc.dt, "tustin") if controller.dt == 0 else controller
    loop = ct.ss(ct.feedback(pd * kd, np.eye(p)))
    rho = float(np.abs(np.linalg.eigvals(np.atleast_2d(loop.A))).max()) if loop.nstates else 0
    if not rho < 1:
        raise ScenarioError(f"{sc.source}: the inner loop [loop] around [plant] is unstable "
                            f"(largest closed-loop pole modulus {rho:.6g} >= 1)")
    return loop


def _matrix(value, rows: int, cols: int, key: str, sc) -> np.ndarray:
    """A gain for an ``rows x cols`` slot: a matrix of that shape, or ``s`` as ``s I``."""
    if not isinstance(value, list):
        if rows != cols:
            raise DimensionError(f"{sc.source}: [law] {key} = {value!r}: a number means "
                                 f"{value!r} I, but the gain must be {rows} x {cols}; give "
                                 "the matrix")
        return float(value) * np.eye(rows)
    M = np.asarray(value, float)
    if M.shape != (rows, cols):
        raise DimensionError(f"{sc.source}: [law] {key} is {M.shape[0]} x {M.shape[1]}, the "
                             f"map the law acts on is {cols} x {rows} (outputs x inputs), so "
                             f"{key} must be {rows} x {cols} (inputs x outputs)")
    return M


def mimo_law(sc, p: int, m: int):
    """The law of ``[law]`` for a ``p x m`` map (a norm-optimal law is bound later).

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[law]``, ``N`` and ``dt``).
    p, m : int
        Outputs and inputs of the map the law acts on: gains are ``m x p`` (a number
        ``s`` means ``s I`` when ``p == m``).

    Returns
    -------
    LearningLaw
        An Arimoto (P, PD), FIR, current-iteration or norm-optimal law with matrix gains.

    Raises
    ------
    DimensionError
        When a gain has the wrong shape, a number is given for a non-square map, or FIR
        taps are numbers instead of matrices.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import system
    >>> I2 = [[1.0, 0.0], [0.0, 1.0]]
    >>> sc = parse_generic({"plant": {"A": [[0.5, 0.0], [0.0, 0.5]], "B": I2, "C": I2,
    ...                               "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01},
    ...                     "reference": {"type": "step", "amplitude": [1.0, 2.0]}})
    >>> G = system(sc.plant)                       # 2 x 2, two decoupled lags
    >>> from liftedilc.scenario.mimo import mimo_law
    >>> mimo_law(sc, 2, 2).name
    'P-type (matrix gain)'
    """
    from liftedilc.laws import (
        ArimotoLaw,
        FIRLaw,
        NormOptimalLaw,
        current_iteration_law,
        p_type,
        pd_type,
    )

    L, N, dt = sc.law, sc.N, sc.dt
    kind, lead = L["type"], L.get("lead", 0)
    if kind == "p":
        return ArimotoLaw(p_type(_matrix(L["kp"], m, p, "kp", sc), N, lead=lead),
                          label="P-type (matrix gain)")
    if kind == "pd":
        return ArimotoLaw(pd_type(_matrix(L["kp"], m, p, "kp", sc),
                                  _matrix(L["kd"], m, p, "kd", sc), N, dt=dt, lead=lead),
                          label="PD-type (matrix gains)")
    if kind == "fir":
        taps = L["taps"]
        if not taps or not isinstance(taps[0], list):
            raise DimensionError(f"{sc.source}: [law] taps: a MIMO FIR law takes a list of "
                                 f"{m} x {p} matrices (taps[j] = L_(j - lead)), got numbers")
        return FIRLaw(np.stack([_matrix(x, m, p, f"taps[{j}]", sc) for j, x in enumerate(taps)]),
                      lead, N, L.get("window", "pre-actuated"), label="FIR (matrix taps)")
    if kind == "current-iteration":
        P = None if L.get("P") is None else _matrix(L["P"], m, p, "P", sc)
        return current_iteration_law(P, p_type(_matrix(L["Q"], m, p, "Q", sc), N), N, dt=dt)
    return NormOptimalLaw(we=_matrix(L.get("we", 1.0), p, p, "we", sc),
                          wdu=_matrix(L.get("wdu", 1e-3), m, m, "wdu", sc),
                          wu=_matrix(L.get("wu", 0.0), m, m, "wu", sc))


def _channels(value, p: int, key: str, sc) -> np.ndarray:
    if not isinstance(value, list):
        return np.full(p, float(value))
    if len(value) != p:
        raise DimensionError(f"{sc.source}: [reference] {key} has {len(value)} values, the "
                             f"plant has {p} outputs (one value per output channel)")
    return np.asarray(value, float)


def mimo_reference(sc, shift: int, p: int) -> np.ndarray:
    """The reference on the error window, time-major (``N p`` samples: ``r(t)[i]``).

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[reference]``: amplitude, frequency [Hz] and start [s] a number
        or one value per output).
    shift : int
        Samples from the input window to the error window.
    p : int
        Output channels.

    Returns
    -------
    ndarray, shape (N p,)
        ``[r_1(0), ..., r_p(0), r_1(1), ...]``, output unit.

    Raises
    ------
    DimensionError
        When a per-channel list does not have ``p`` values.
    ScenarioError
        When a CSV reference has another length, sample time or unit.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.build import system
    >>> I2 = [[1.0, 0.0], [0.0, 1.0]]
    >>> sc = parse_generic({"plant": {"A": [[0.5, 0.0], [0.0, 0.5]], "B": I2, "C": I2,
    ...                               "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01},
    ...                     "reference": {"type": "step", "amplitude": [1.0, 2.0]}})
    >>> G = system(sc.plant)                       # 2 x 2, two decoupled lags
    >>> from liftedilc.scenario.mimo import mimo_reference
    >>> mimo_reference(sc, 1, 2)
    array([1., 2., 1., 2., 1., 2.])
    """
    from liftedilc.scenario.data import check_unit, read_table, sample_time

    ref = sc.reference
    if ref["type"] == "csv":
        tab = read_table(ref["file"], (p + 1,), "reference")
        v = tab.values
        if v.shape[0] != sc.N:
            raise ScenarioError(f"reference file {tab.path}: {v.shape[0]} samples, the trial "
                                f"has N = {sc.N}")
        got = sample_time(v[:, 0], tab.path, "reference")
        if abs(got - sc.dt) > 1e-6 * sc.dt:
            raise ScenarioError(f"reference file {tab.path}: sample time {got:.9g} s, the "
                                f"scenario's is {sc.dt:.9g} s")
        for col in range(1, p + 1):
            check_unit(tab, col, sc.units[1], "reference")
        return v[:, 1:].ravel().copy()
    t = (sc.dt * (shift + np.arange(sc.N)))[:, None]
    amp = _channels(ref["amplitude"], p, "amplitude", sc)
    if ref["type"] == "harmonic":
        f = _channels(ref["frequency"], p, "frequency", sc)
        return (amp * np.sin(2 * np.pi * f * t)).ravel()
    start = _channels(ref["start"], p, "start", sc)
    return (amp * (t >= start)).ravel()


def refuse_siso_lists(sc) -> None:
    """A SISO scenario with per-channel lists or matrix gains: one clear error.

    Parameters
    ----------
    sc : GenericScenario
        A scenario with a SISO plant.

    Raises
    ------
    DimensionError
        Naming every key given per channel.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.mimo import refuse_siso_lists
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": [[0.5]]}, "trial": {"N": 3, "dt": 0.01}})
    >>> refuse_siso_lists(sc)
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: <dict>: [law] kp given per channel (a list or matrix), ...
    """
    lists = [f"[reference] {k}" for k in ("amplitude", "frequency", "start")
             if isinstance(sc.reference.get(k), list)]
    lists += [f"[law] {k}" for k in ("kp", "kd", "P", "Q", "we", "wdu", "wu")
              if isinstance(sc.law.get(k), list)]
    taps = sc.law.get("taps")
    lists += ["[law] taps"] if taps and isinstance(taps[0], list) else []
    if lists:
        raise DimensionError(f"{sc.source}: {', '.join(lists)} given per channel (a list or "
                             "matrix), but [plant] has one input and one output; give numbers")


__all__ = ["MIMO_LAW_TYPES", "tf_matrix", "is_mimo", "refuse_unsupported", "discrete_map",
           "delayed",
           "mimo_law", "mimo_reference", "refuse_siso_lists"]
