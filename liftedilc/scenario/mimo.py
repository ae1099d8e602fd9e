"""Channel counts in generic scenario files: gain shapes, per-channel lists, refusals.

The one builder (:mod:`liftedilc.scenario.build`) takes a ``[plant]`` with ``p`` outputs
and ``m`` inputs (``ss`` matrices, or a ``tf`` in python-control's MIMO form: ``num[i][j]``,
``den[i][j]`` the channel from input ``j`` to output ``i``); SISO is ``p = m = 1``. The
plant is lifted time-major (:func:`liftedilc.lifting.lift`: block ``(i, j)`` of the lifted
map is the ``p x m`` Markov parameter ``h_{shift+i-j}``; signals are stacked ``[x(0) all
channels, x(1) all channels, ...]``, ``docs/theory/mimo.md``). An optional ``[loop]`` is
an ``m x p`` controller ``v = K (rho - y) + w``; the ILC input is added to the setpoint
``rho``, so the law acts on the ``p x p`` closed loop ``rho -> y``. The law's gains are
``m' x p'`` matrices for the ``p' x m'`` map the law acts on (a number ``s`` is ``s I``
when that map is square, the number itself when it is ``1 x 1``). This module holds what
depends on the channel count: the shapes (:func:`gain`, :func:`channel_values`, each
mismatch one :class:`~liftedilc.errors.DimensionError` naming the file and both shapes),
what a multichannel scenario cannot have yet (:func:`refuse_unsupported`), what a SISO one
cannot be given (:func:`refuse_siso_lists`), and the realization of a transfer matrix.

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


def gain(value, rows: int, cols: int, key: str, sc):
    """A gain for a ``rows x cols`` slot: a matrix of that shape, or a number ``s``.

    Parameters
    ----------
    value : float or nested list
        The ``[law]`` value: a number, or a matrix (list of rows).
    rows, cols : int
        The slot's shape (``m x p`` for the gain of a ``p x m`` map).
    key : str
        The ``[law]`` key, for messages.
    sc : GenericScenario
        The scenario (its file name, for messages).

    Returns
    -------
    float or ndarray
        The number itself for a ``1 x 1`` slot (a scalar law), ``s I`` for another square
        one, else the matrix.

    Raises
    ------
    DimensionError
        When the matrix has another shape, or a number is given for a non-square slot.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.mimo import gain
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01}})
    >>> gain(0.5, 1, 1, "kp", sc), gain(0.5, 2, 2, "kp", sc).tolist()
    (0.5, [[0.5, 0.0], [0.0, 0.5]])
    >>> gain([[1.0, 2.0]], 2, 1, "kp", sc)
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: <dict>: [law] kp is 1 x 2, the map the law acts on ...
    """
    if not isinstance(value, list):
        if rows != cols:
            raise DimensionError(f"{sc.source}: [law] {key} = {value!r}: a number means "
                                 f"{value!r} I, but the gain must be {rows} x {cols}; give "
                                 "the matrix")
        return float(value) if rows == 1 else float(value) * np.eye(rows)
    M = np.asarray(value, float)
    if M.shape != (rows, cols):
        raise DimensionError(f"{sc.source}: [law] {key} is {M.shape[0]} x {M.shape[1]}, the "
                             f"map the law acts on is {cols} x {rows} (outputs x inputs), so "
                             f"{key} must be {rows} x {cols} (inputs x outputs)")
    return M


def channel_values(value, p: int, key: str, sc) -> np.ndarray:
    """A ``[reference]`` value for ``p`` outputs: a number for all, or one per output.

    Parameters
    ----------
    value : float or list of float
        The value (amplitude, frequency [Hz] or start [s]).
    p : int
        Output channels.
    key : str
        The ``[reference]`` key, for messages.
    sc : GenericScenario
        The scenario (its file name, for messages).

    Returns
    -------
    ndarray, shape (p,)
        One value per output.

    Raises
    ------
    DimensionError
        When a list does not have ``p`` values.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.mimo import channel_values
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, -0.5], "dt": 0.01},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 3, "dt": 0.01}})
    >>> channel_values(2.0, 2, "amplitude", sc).tolist()
    [2.0, 2.0]
    >>> channel_values([1.0, 2.0, 3.0], 2, "amplitude", sc)
    Traceback (most recent call last):
    ...
    liftedilc.errors.DimensionError: <dict>: [reference] amplitude has 3 values, the plant ...
    """
    if not isinstance(value, list):
        return np.full(p, float(value))
    if len(value) != p:
        raise DimensionError(f"{sc.source}: [reference] {key} has {len(value)} values, the "
                             f"plant has {p} outputs (one value per output channel)")
    return np.asarray(value, float)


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


__all__ = ["MIMO_LAW_TYPES", "tf_matrix", "is_mimo", "refuse_unsupported", "delayed", "gain",
           "channel_values", "refuse_siso_lists"]
