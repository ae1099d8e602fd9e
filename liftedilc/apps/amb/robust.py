r"""The bearing's robust Q-filtered ILC: uncertainty members, noise and voltage maps, validation.

ILC corrects the setpoint ``rho = r + u`` of the stabilized loop (inner feedback
:func:`~liftedilc.apps.amb.amb_feedback`, Tustin, all poles at -2000 1/s), ``Ts = 1e-5``,
``N = 1000``, on the pre-actuated input window ``u(-lead .. N-1)``. What
``docs/theory/robust-ilc.md`` derives, here with the bearing's numbers:

How each uncertainty enters (the ILC plant is the *closed* loop ``T = P K / (1 + P K)``):

* mass x0.7 .. x1.8, coil resistance -20 .. +25 %, an amplifier pole at 5 kHz and one
  sample of computation delay in the loop all sit *inside* the feedback loop: each
  perturbed closed loop is built exactly (:func:`bearing_loop`) and checked exactly as a
  member of a :class:`~liftedilc.uncertainty.ParametricSet` (a grid of the mass x R box,
  each point with and without the amplifier pole and the loop delay). Nothing is proven
  *between* grid points of the box.
* an unknown delay of 0..1 samples of the ILC signal itself (outside the loop):
  :class:`~liftedilc.uncertainty.InputDelay`, applied to every member.
* unmodelled fast dynamics (sensor, eddy currents, further amplifier lags): every stable
  discrete multiplicative perturbation ``P (1 + Delta)`` of the sampled open loop with
  ``|Delta| <= w`` (:func:`lag_weight`, a first-order lag's relative error). In closed loop
  it is ``T' = T (1 + S Delta / (1 + T Delta))`` exactly, so ``|T'/T - 1| <= |S| w /
  (1 - |T| w)`` whenever ``|T| w < 1`` (which is also the small-gain condition for the
  perturbed loop's stability); :func:`closed_loop_weight` bounds that rigorously on cells
  of an FFT grid for every loop member and returns the envelope as a table weight.

Noise (:func:`noise_figures`): white sensor noise ``n`` enters the measured error as
``-S n`` and the applied voltage as ``-V n`` (``V`` the setpoint-to-voltage map of the
loop), both lifted over the window, and the stationary covariance comes from
:func:`liftedilc.noise.stationary_noise`. :func:`simulate_bearing` runs the trials sample
by sample (linear or nonlinear bearing, noise, the law implemented with
``scipy.signal.lfilter``), independently of every lifted map.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import (
    NumericalError,
    ParameterError,
    PhysicalLimitError,
    UnstableLoopError,
)
from liftedilc.lifting import discretize, lift
from liftedilc.loops import InnerLoop, inner_loop
from liftedilc.noise import NoiseResult, stationary_noise
from liftedilc.operators.frequency import realization_frequency_response
from liftedilc.operators.statespace import realization
from liftedilc.robust import factor, one_minus
from liftedilc.robust_factors import cell_bounds
from liftedilc.uncertainty import InputDelay, MultiplicativeWeight, ParametricSet

from .design import AMB_DT, AMBNonlinearPlant, amb_feedback
from .limits import LimitSet, trial_limits
from .model import AMB_DEFAULT, AMBParameters, amb_linear_model, amb_matrices

#: Reference amplitude (m): 10 um, 1.3 % of the 0.78 mm air gap (the paper's 0.5 mm is 64 %).
AMB_REFERENCE_AMPLITUDE = 1e-5

#: Peak voltage limit of the amplifier (V). **Assumed**: no published figure for the
#: AMrotor rig's amplifier was found. Plausible because tracking 10 um at 3000 rad/s needs
#: about ``Ls w i = 70 V`` (``i = m w^2 x / ki = 2.5 A``) and switching amplifiers of
#: bearings this size run on DC links of a few hundred volts; 150 V leaves twice the need.
AMB_VOLTAGE_LIMIT = 150.0

#: The constrained update enforces the current and voltage limits on the *linear* loop
#: model; the nonlinear bearing and the sensor noise move the applied values (measured: up
#: to 0.3 % above the model's current at the bias edge). The projection therefore aims
#: this fraction below each stated limit; the check is against the stated limit.
LIMIT_MODEL_MARGIN = 0.02

#: Trial-stationary rms limit of the applied voltage under sensor noise (V).
AMB_NOISE_RMS_LIMIT = 10.0

#: Sensor noise of the acceptance test: white, 1e-7 m rms (0.1 um).
AMB_NOISE_SIGMA = 1e-7

#: The uncertainty of the acceptance test.
MASS_RANGE = (0.7, 1.8)
RESISTANCE_RANGE = (0.8, 1.25)
AMPLIFIER_HZ = 5000.0
LOOP_DELAY = 1
ILC_DELAY = 1

#: Corner frequency of the unmodelled first-order lag covered by the multiplicative disk.
UNMODELLED_LAG_HZ = 20e3

#: Design knobs of the robust filter (see ``docs/theory/robust-ilc.md`` for the choice).
ROBUST_CAUSAL_TAPS = 40
#: Lead taps of L. Over the last ``lead`` input samples of a trial the lead taps would need
#: errors after its end: those rows learn with a truncated filter, and with 40 lead taps
#: they made the finite-window map at N = 1000 non-monotonic (1.039, the symbol bound
#: 0.981). Five lead taps cover the loop's phase lag in the band as well (converged-error
#: figure 0.042 vs 0.054 at 1.4 kHz) with a short truncated edge (0.49 at N = 1000).
ROBUST_LEAD = 5
ROBUST_Q_ORDER = 2
ROBUST_Q_CUTOFFS_HZ = (700.0, 1000.0, 1400.0)
ROBUST_BAND_HZ = (50.0, 600.0)
ROBUST_MAX_GAIN = 30.0
ROBUST_GRID = 128

#: Trial length of the acceptance (finite-window certificates of T_u).
ROBUST_WINDOW_N = 1000

#: FFT grid of the closed-loop weight table (cells of ``1/(M dt)`` Hz).
WEIGHT_GRID = 2**14


# -----------------------------------------------------------------------------------------
# members
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BearingLoop:
    """One (perturbed) bearing in the nominal discrete inner loop.

    ``loop.system``: inputs ``[rho, w, d]``, outputs ``[y, v]`` (discrete). Built by
    :func:`bearing_loop`.

    Parameters
    ----------
    label : str
        The member in words (``"mass x1.8, R x1.25, amplifier 5 kHz, loop delay 1"``).
    mass, resistance : float
        Factors on the bearing's mass and coil resistance.
    amplifier_hz : float or None
        The amplifier pole in the voltage path (None: none).
    loop_delay : int
        Samples of computation delay inside the loop.
    loop : InnerLoop
        The discrete closed loop (:func:`liftedilc.loops.inner_loop`).
    sensor_gain : float, optional
        Factor on the sensor's gain (default 1).
    mode : tuple or None, optional
        The flexible rotor mode ``(f_n [Hz], zeta, participation)``, or None.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.apps.amb.robust import bearing_loop
    >>> lp = bearing_loop()
    >>> lp.label, round(float(ct.dcgain(lp.setpoint_to_x)), 4)
    ('mass x1, R x1', 1.0153)
    >>> lp.setpoint_to_voltage.ninputs, lp.loop.dt
    (1, 1e-05)
    """

    label: str
    mass: float
    resistance: float
    amplifier_hz: float | None
    loop_delay: int
    loop: InnerLoop
    sensor_gain: float = 1.0
    mode: tuple | None = None

    @property
    def setpoint_to_x(self) -> ct.StateSpace:
        return self.loop.system[0, 0]

    @property
    def setpoint_to_voltage(self) -> ct.StateSpace:
        return self.loop.system[1, 0]


def _label(mass: float, resistance: float, amplifier_hz, loop_delay: int,
           sensor_gain: float = 1.0, mode=None) -> str:
    parts = [f"mass x{mass:.4g}", f"R x{resistance:.4g}"]
    if sensor_gain != 1.0:
        parts.append(f"sensor x{sensor_gain:.4g}")
    if amplifier_hz:
        parts.append(f"amplifier {amplifier_hz / 1e3:g} kHz")
    if loop_delay:
        parts.append(f"loop delay {loop_delay}")
    if mode is not None:
        parts.append(f"mode {mode[0]:.5g} Hz, zeta {mode[1]:.3g}, participation "
                     f"{mode[2]:+.3g}")
    return ", ".join(parts)


def flexible_plant(params: AMBParameters, mode) -> ct.StateSpace:
    """The bearing seen through one flexible rotor mode: ``P (1 + p w_n^2 / (s^2 + 2 zeta w_n
    s + w_n^2))``.

    ``mode = (f_n [Hz], zeta, p)``. The sensor reads ``x + p eta`` with ``eta'' + 2 zeta w_n
    eta' + w_n^2 eta = w_n^2 x`` (the mode is excited by the rigid-body motion), so every
    input (voltage, force) sees the factor above: 1 below the mode, ``1 + p`` above it and
    ``|1 - j p / (2 zeta)|`` at ``w_n`` (10 % and ``zeta = 0.005``: a factor 10). This is the
    convention of the acceptance test (``docs/theory/parameter-boxes.md``): ``p > 0`` is
    called *collocated* there, ``p < 0`` *non-collocated*. In residue form the mode adds
    ``-p w_n^2 / (m s^2 (s^2 + ...))``-type terms: for ``p < 0`` the anti-resonance lies
    below the resonance (the pattern of a sensor and actuator on the same side of the
    mode's node), for ``p > 0`` above it.

    Parameters
    ----------
    params : AMBParameters
        The bearing (:data:`~liftedilc.apps.amb.AMB_DEFAULT` for the rig).
    mode : tuple
        ``(f_n [Hz], zeta, p)``: the mode's frequency, damping ratio and participation.

    Returns
    -------
    control.StateSpace
        Continuous, inputs ``[u, F_s]`` (voltage, force), output ``x`` (what the sensor
        reads); the rigid model's three states and the mode's two.

    Raises
    ------
    ParameterError
        When the mode frequency or damping is not positive.

    Examples
    --------
    At the mode, 10 % participation and ``zeta = 0.005`` multiply the rigid bearing's
    response by ``|1 - j p / (2 zeta)| = sqrt(101)``:

    >>> import math
    >>> from liftedilc.apps.amb import AMB_DEFAULT
    >>> from liftedilc.apps.amb.model import amb_linear_model
    >>> from liftedilc.apps.amb.robust import flexible_plant
    >>> P = flexible_plant(AMB_DEFAULT, (800.0, 0.005, 0.1))
    >>> s = 2j * math.pi * 800.0
    >>> ratio = abs(P(s)[0, 0] / amb_linear_model(AMB_DEFAULT)(s)[0, 0])
    >>> round(float(ratio), 6), round(math.sqrt(101), 6)
    (10.049876, 10.049876)
    >>> from liftedilc.errors import ParameterError
    >>> try:
    ...     flexible_plant(AMB_DEFAULT, (0.0, 0.005, 0.1))
    ... except ParameterError as exc:
    ...     print(exc)
    mode frequency must be > 0, got 0.0
    """
    fn, zeta, part = (float(v) for v in mode)
    wn = 2 * math.pi * as_positive(fn, "mode frequency")
    A, Bu, Bd, C = amb_matrices(params)
    Am = np.zeros((5, 5))
    Am[:3, :3] = A
    Am[3, 4] = 1.0
    Am[4, 0] = wn**2
    Am[4, 3], Am[4, 4] = -wn**2, -2 * as_positive(zeta, "mode damping") * wn
    B = np.zeros((5, 2))
    B[:3, :1], B[:3, 1:] = Bu, Bd
    Cm = np.hstack([C, [[part, 0.0]]])
    return ct.ss(Am, B, Cm, np.zeros((1, 2)), inputs=["u", "F_s"], outputs=["x"])


def bearing_loop(mass: float = 1.0, resistance: float = 1.0, amplifier_hz: float | None = None,
                 loop_delay: int = 0, *, params: AMBParameters = AMB_DEFAULT,
                 dt: float = AMB_DT, feedback=None, sensor_gain: float = 1.0,
                 mode=None) -> BearingLoop:
    """The nominal controller closed around a perturbed bearing (exactly, discrete).

    ``mass``, ``resistance``: factors on the parameters; ``amplifier_hz``: a first-order
    pole ``w_a/(s + w_a)`` in the voltage path (before ZOH sampling); ``loop_delay``: samples
    of delay between the controller output and the plant input (computation time);
    ``sensor_gain``: the sensor reads ``k x`` -- the controller and the learning law both
    see it, so the loop's output ``y`` (and :attr:`BearingLoop.setpoint_to_x`, the ILC
    plant) is the *measured* displacement; ``mode``: a flexible rotor mode ``(f_n [Hz],
    zeta, participation)`` (:func:`flexible_plant`).

    Raises
    ------
    UnstableLoopError
        When the nominal controller does not stabilize this bearing (the member is named).

    Parameters
    ----------
    mass, resistance : float, optional
        Factors on the mass and the coil resistance (default 1).
    amplifier_hz : float or None, optional
        Amplifier pole [Hz] (default None: none).
    loop_delay : int, optional
        Samples of computation delay (default 0).
    params : AMBParameters, optional
        The nominal bearing (default the rig's :data:`~liftedilc.apps.amb.AMB_DEFAULT`).
    dt : float, optional
        Sampling time [s] (default ``AMB_DT = 1e-5``).
    feedback : optional
        The nominal controller (default :func:`~liftedilc.apps.amb.amb_feedback` of
        ``params``); it is not redesigned for the perturbed bearing.
    sensor_gain : float, optional
        Factor on the sensor's gain (default 1).
    mode : tuple or None, optional
        A flexible rotor mode ``(f_n [Hz], zeta, participation)``.

    Returns
    -------
    BearingLoop
        The member, labelled.

    Examples
    --------
    >>> from liftedilc.apps.amb.robust import bearing_loop
    >>> lp = bearing_loop(1.8, 1.25, 5000.0, 1)
    >>> lp.label
    'mass x1.8, R x1.25, amplifier 5 kHz, loop delay 1'
    >>> lp.loop.system.A.shape[0] - bearing_loop().loop.system.A.shape[0]  # pole, delay
    2
    """
    dt = as_positive(dt, "dt")
    loop_delay = as_int(loop_delay, "loop_delay", minimum=0)
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    Pd = _sampled_bearing(
        params, as_positive(mass, "mass"), as_positive(resistance, "resistance"),
        1.0 if sensor_gain == 1.0 else as_positive(sensor_gain, "sensor_gain"),
        None if amplifier_hz is None else as_positive(amplifier_hz, "amplifier_hz"),
        None if mode is None else tuple(mode), dt)
    if loop_delay:
        Pd = Pd * _delay_block(loop_delay, dt)
    label = _label(mass, resistance, amplifier_hz, loop_delay, sensor_gain, mode)
    try:
        loop = inner_loop(Pd, fb.discrete if hasattr(fb, "discrete") else fb, dt=dt)
    except UnstableLoopError as exc:
        raise UnstableLoopError(f"{label}: the inner loop is unstable ({exc}); learning is "
                                "not certified on it") from exc
    return BearingLoop(label, float(mass), float(resistance), amplifier_hz, loop_delay, loop,
                       float(sensor_gain), mode)


@functools.lru_cache(maxsize=8)
def _sampled_bearing(params: AMBParameters, mass: float, resistance: float, sensor_gain,
                     amplifier_hz, mode, dt: float) -> ct.StateSpace:
    """The ZOH-sampled bearing of :func:`bearing_loop` before its loop delay (kept: a point
    of a box is closed with each loop delay, the same plant each time; the arguments
    checked by the caller)."""
    p = dataclasses.replace(params, mass=params.mass * mass,
                            resistance=params.resistance * resistance)
    P = amb_linear_model(p) if mode is None else flexible_plant(p, mode)
    if sensor_gain != 1.0:
        P = ct.ss(P.A, P.B, sensor_gain * np.asarray(P.C), P.D)
    if amplifier_hz is not None:
        wa = 2 * math.pi * amplifier_hz
        amp = ct.ss([[-wa]], [[wa, 0.0]], [[1.0], [0.0]], [[0.0, 0.0], [0.0, 1.0]])
        P = P * amp
    return discretize(P, dt=dt)


@functools.lru_cache(maxsize=4)
def _delay_block(loop_delay: int, dt: float) -> ct.StateSpace:
    """``z^-d`` on the voltage input, 1 on the force (the same for every member: built
    once, most of a loop's construction otherwise)."""
    z = ct.ss(ct.tf([1.0], [1.0] + [0.0] * loop_delay, dt))
    return ct.append(z, ct.ss([], [], [], [[1.0]], dt))


def bearing_members(*, masses=(MASS_RANGE[0], 1.0, MASS_RANGE[1]),
                    resistances=(RESISTANCE_RANGE[0], 1.0, RESISTANCE_RANGE[1]),
                    amplifier_hz: float | None = AMPLIFIER_HZ, loop_delay: int = LOOP_DELAY,
                    params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT,
                    feedback=None) -> list:
    """Every grid point of the mass x R box, with and without the amplifier pole and delay.

    The nominal loop (mass x1, R x1, nothing added) is excluded (it is the nominal plant).
    ``feedback``: the nominal controller (default :func:`amb_feedback` of ``params``).

    Parameters
    ----------
    masses, resistances : sequence of float, optional
        The grid's mass and resistance factors (default the ends of :data:`MASS_RANGE`,
        :data:`RESISTANCE_RANGE` and 1).
    amplifier_hz : float or None, optional
        The amplifier pole added to every grid point (None: none).
    loop_delay : int, optional
        The loop delay added to every grid point (0: none).
    params : AMBParameters, optional
        The nominal bearing.
    dt : float, optional
        Sampling time [s].
    feedback : optional
        The nominal controller.

    Returns
    -------
    list of BearingLoop
        ``len(masses) * len(resistances) * 2 * 2`` members (a factor 2 fewer each without
        amplifier pole or delay), less the nominal loop when it is on the grid.

    Examples
    --------
    >>> from liftedilc.apps.amb.robust import bearing_members
    >>> [m.label for m in bearing_members(masses=(1.0,), resistances=(1.0,))]
    ... # doctest: +NORMALIZE_WHITESPACE
    ['mass x1, R x1, loop delay 1', 'mass x1, R x1, amplifier 5 kHz',
     'mass x1, R x1, amplifier 5 kHz, loop delay 1']
    >>> len(bearing_members())  # 3 x 3 grid x (amplifier, delay) - nominal
    35
    """
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    amps = (None,) if amplifier_hz is None else (None, amplifier_hz)
    delays = (0,) if not loop_delay else (0, loop_delay)
    out = []
    for m in masses:
        for r in resistances:
            for a in amps:
                for d in delays:
                    if m == 1.0 and r == 1.0 and a is None and d == 0:
                        continue
                    out.append(bearing_loop(m, r, a, d, params=params, dt=dt, feedback=fb))
    return out


def lag_weight(omega: np.ndarray, lag_hz: float, *, dt: float) -> np.ndarray:
    """``|1/(1 + j w/w_u) - 1| = (w/w_u)/sqrt(1 + (w/w_u)^2)`` at ``omega`` rad/sample.

    The relative error of an unmodelled first-order lag at ``lag_hz``; increasing in
    ``omega`` (so its value at a cell's upper end bounds it on the cell).

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/sample].
    lag_hz : float
        Corner frequency of the lag [Hz].
    dt : float
        Sampling time [s].

    Returns
    -------
    ndarray
        The weight at each ``omega``, in ``[0, 1)``.

    Examples
    --------
    At the corner the relative error is ``1/sqrt(2)``:

    >>> import math
    >>> from liftedilc.apps.amb.robust import lag_weight
    >>> w_corner = 2 * math.pi * 20e3 * 1e-5
    >>> lag_weight([0.0, w_corner], 20e3, dt=1e-5).round(6).tolist()
    [0.0, 0.707107]
    """
    x = np.asarray(omega, dtype=float) / (2 * math.pi * lag_hz * dt)
    return x / np.sqrt(1 + x * x)


def closed_loop_weight(loops, *, lag_hz: float = UNMODELLED_LAG_HZ, dt: float = AMB_DT,
                       grid: int = WEIGHT_GRID) -> MultiplicativeWeight:
    """Table weight bounding ``|S| w / (1 - |T| w)`` over every loop, rigorously per cell.

    On the FFT grid ``w_i = 2 pi i / M`` each cell ``|w - w_i| <= pi/M`` gets the bound
    with ``|S|``, ``|T|`` replaced by their rigorous cell upper bounds
    (:func:`liftedilc.robust_factors.cell_bounds`) and ``w`` by its value at the cell's upper end;
    between two table points the weight takes the larger value, which covers both cells.

    Raises
    ------
    ParameterError
        When ``|T| w >= 1`` on some cell: the small-gain condition fails, the perturbed
        loop may be unstable and the disk says nothing.

    Parameters
    ----------
    loops : sequence of BearingLoop
        The loops (nominal and members) the weight must cover.
    lag_hz : float, optional
        Corner of the unmodelled lag (default :data:`UNMODELLED_LAG_HZ`).
    dt : float, optional
        Sampling time [s].
    grid : int, optional
        FFT grid size ``M`` of the table (default :data:`WEIGHT_GRID`).

    Returns
    -------
    MultiplicativeWeight
        A table weight on ``M/2 + 1`` points of ``[0, pi]``.

    Examples
    --------
    >>> from liftedilc.apps.amb.robust import bearing_loop, closed_loop_weight
    >>> W = closed_loop_weight([bearing_loop()], grid=2**10)
    >>> W.name
    'unmodelled lag at 20000 Hz, closed loop'
    """
    M = as_int(grid, "grid", minimum=16)
    om = 2 * math.pi * np.arange(M // 2 + 1) / M
    w_up = lag_weight(np.minimum(om + math.pi / M, math.pi), lag_hz, dt=dt)
    env = np.zeros(om.size)
    for lp in loops:
        T = factor(lp.setpoint_to_x)
        S = one_minus(T)
        Mi = M
        while Mi < 2 * T.c.size:
            Mi *= 2
        step = Mi // M
        Tu = cell_bounds(T, Mi)[0]
        Su = cell_bounds(S, Mi)[0]
        # A coarse cell is the union of `step` fine cells around it: take their maximum.
        Tu, Su = (_coarsen(x, step) for x in (Tu, Su))
        tw = Tu * w_up
        if np.any(tw >= 1.0):
            i = int(np.argmax(tw))
            raise ParameterError(
                f"{lp.label}: |T| w reaches {tw[i]:.4g} >= 1 near "
                f"{om[i] / (2 * math.pi * dt):.5g} Hz: the unmodelled lag at {lag_hz:g} Hz "
                "may destabilize the loop (no small-gain proof)")
        env = np.maximum(env, Su * w_up / (1.0 - tw))
    return MultiplicativeWeight((om, env), name=f"unmodelled lag at {lag_hz:g} Hz, closed loop")


def _coarsen(fine: np.ndarray, step: int) -> np.ndarray:
    """Max over the fine cells covering each coarse cell (coarse point ``i`` = fine ``i step``)."""
    if step == 1:
        return fine
    n = (fine.size - 1) // step + 1
    out = np.empty(n)
    half = step // 2
    for k in range(-half, half + 1):
        idx = np.clip(np.arange(n) * step + k, 0, fine.size - 1)
        out = fine[idx] if k == -half else np.maximum(out, fine[idx])
    return out


def bearing_uncertainty(loops=None, *, ilc_delay: int = ILC_DELAY,
                        lag_hz: float | None = UNMODELLED_LAG_HZ,
                        dt: float = AMB_DT, nominal: BearingLoop | None = None) -> tuple:
    """``(InputDelay, ParametricSet of the loops, closed-loop weight)`` for the robust check.

    Parameters
    ----------
    loops : sequence of BearingLoop, optional
        The members (default :func:`bearing_members`); an empty sequence: no parametric
        set.
    ilc_delay : int, optional
        Unknown delay of the ILC signal, ``0..ilc_delay`` samples.
    lag_hz : float or None, optional
        Corner of the unmodelled lag (None: no weight).
    dt : float, optional
        Sampling time [s].
    nominal : BearingLoop, optional
        The nominal loop, covered by the weight too (default :func:`bearing_loop`).

    Returns
    -------
    tuple
        The uncertainty model for :func:`liftedilc.robust.robust_condition`.

    Examples
    --------
    >>> from liftedilc.apps.amb.robust import bearing_members, bearing_uncertainty
    >>> loops = bearing_members(masses=(1.0,), resistances=(1.0,))
    >>> unc = bearing_uncertainty(loops, lag_hz=None)
    >>> [type(u).__name__ for u in unc], unc[1].labels[0]
    (['InputDelay', 'ParametricSet'], 'mass x1, R x1, loop delay 1')
    """
    loops = bearing_members(dt=dt) if loops is None else list(loops)
    unc = [InputDelay(ilc_delay)]
    if loops:
        unc.append(ParametricSet(tuple(lp.setpoint_to_x for lp in loops),
                                 labels=tuple(lp.label for lp in loops),
                                 name="perturbed loops"))
    if lag_hz is not None:
        nominal = bearing_loop(dt=dt) if nominal is None else nominal
        unc.append(closed_loop_weight([nominal, *loops], lag_hz=lag_hz, dt=dt))
    return tuple(unc)


# -----------------------------------------------------------------------------------------
# lifted maps of the window, noise
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BearingMaps:
    """Dense lifted maps over the pre-actuated window (``N_u = N + lead`` input samples).

    ``G``: setpoint ``rho(-lead..N-1)`` to ``x(1-lead..N)`` (``N_u x N_u``); ``Ge``: its
    last ``N`` rows; ``V``: setpoint to voltage ``v(-lead..N-1)``; ``Se``: noise
    ``n(-lead..N)`` to the measured error on ``1..N`` (``N x (N_u + 1)``). Built by
    :func:`bearing_maps`.

    Parameters
    ----------
    N : int
        Trial length (error samples ``1..N``).
    lead : int
        Pre-actuated input samples.
    G, V, Se : ndarray
        The maps above.

    Examples
    --------
    >>> from liftedilc.apps.amb.robust import bearing_loop, bearing_maps
    >>> m = bearing_maps(bearing_loop(), 50, 2)
    >>> m.G.shape, m.Ge.shape, m.V.shape, m.Se.shape
    ((52, 52), (50, 52), (52, 52), (50, 53))
    """

    N: int
    lead: int
    G: np.ndarray
    V: np.ndarray
    Se: np.ndarray

    @property
    def Ge(self) -> np.ndarray:
        return self.G[self.lead:]


def bearing_maps(loop: BearingLoop, N: int, lead: int) -> BearingMaps:
    """The lifted maps of one loop on the window (see :class:`BearingMaps`).

    Parameters
    ----------
    loop : BearingLoop
        The loop.
    N : int
        Trial length.
    lead : int
        Pre-actuated input samples.

    Returns
    -------
    BearingMaps
        Dense ``G``, ``V`` and ``Se``.

    Examples
    --------
    ``G`` is lower triangular Toeplitz with the loop's first Markov parameter ``C B`` on
    its diagonal (the displacement answers one sample after the setpoint):

    >>> import numpy as np
    >>> from liftedilc.apps.amb.robust import bearing_loop, bearing_maps
    >>> lp = bearing_loop()
    >>> m = bearing_maps(lp, 50, 0)
    >>> sys = lp.setpoint_to_x
    >>> bool(np.isclose(m.G[0, 0], (sys.C @ sys.B)[0, 0], rtol=1e-12, atol=0))
    True
    >>> bool(np.allclose(np.triu(m.G, 1), 0))
    True
    """
    N = as_int(N, "N", minimum=1)
    lead = as_int(lead, "lead", minimum=0)
    nu = N + lead
    G = lift(loop.setpoint_to_x, nu, shift=1).to_dense()
    V = lift(loop.setpoint_to_voltage, nu, shift=0).to_dense()
    # y = G (rho - n): the controller sees y + n; the measured error is r - y - n.
    Se = np.hstack([G[lead:], np.zeros((N, 1))])
    Se[:, lead + 1:] -= np.eye(N)
    return BearingMaps(N, lead, G, V, Se)


def noise_figures(law, maps: BearingMaps, sigma: float = AMB_NOISE_SIGMA) -> NoiseResult:
    """Trial-stationary rms of the input, the applied voltage and the true tracking error.

    ``u_{k+1} = T_u u_k + Q L (r_e + S_e n_k)``; voltage ``V (u - n)``; true error
    ``r_e - G_e (u - n)`` (the sensor noise moves the rotor through the loop). ``"voltage
    (feedback only)"`` is the voltage of the loop without ILC.

    Parameters
    ----------
    law : QFilteredLaw
        The law on ``maps.N`` (its ``trial_maps`` and ``update``).
    maps : BearingMaps
        The loop's lifted maps.
    sigma : float, optional
        Sensor noise rms [m] (default :data:`AMB_NOISE_SIGMA`).

    Returns
    -------
    NoiseResult
        Its ``rms``: ``"input"``, ``"voltage"``, ``"error"``, ``"voltage (feedback only)"``.

    Examples
    --------
    A slow law adds little voltage to the loop's own noise voltage:

    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=np.array([0.2]), lead=0, Q_forward=Qf,
    ...                          law=lambda N: QFilteredLaw(design.taps, 0, N, Q=Qf,
    ...                                                     zero_phase=True))
    >>> from liftedilc.apps.amb.robust import bearing_loop, bearing_maps, noise_figures
    >>> rms = noise_figures(design.law(50), bearing_maps(bearing_loop(), 50, 0)).rms
    >>> round(rms["voltage (feedback only)"], 3), round(rms["voltage"], 3)
    (1.903, 1.904)
    """
    nu = maps.G.shape[0]
    dense = _dense_law(law, maps.N)
    if dense is None:
        Tu, B = law.trial_maps(maps.G).input, _apply_law(law, maps.Se)
    else:
        # Q and L as matrices: three dense products instead of 2N + 1 filter passes
        # (the same matrices to 1e-13 relative; measured on the bearing's window).
        Qd, Ld = dense
        Tu = Qd - Qd @ (Ld @ maps.Ge)
        B = Qd @ (Ld @ maps.Se)
    Vn = -np.hstack([maps.V, np.zeros((nu, 1))])
    En = np.hstack([maps.Ge, np.zeros((maps.N, 1))])
    return stationary_noise(Tu, B, sigma, outputs={
        "voltage": (maps.V, Vn), "error": (-maps.Ge, En),
        "voltage (feedback only)": (np.zeros((nu, nu)), Vn)})


def _dense_law(law, N: int):
    """``(Q, L)`` of a single-channel Q-filtered FIR law as dense matrices on its window
    (``L``: ``taps[j] = l_(j - lead)``, the input window ``lead`` samples before the error
    window, as :func:`~liftedilc.synthesis.robust_design.window_map`), or ``None`` for a
    law of another form."""
    import scipy.linalg as sla

    q = getattr(law, "q_operator", lambda: None)()
    taps = np.asarray(getattr(law, "taps", np.zeros(0)), dtype=float)
    if q is None or not hasattr(q, "to_dense") or taps.ndim != 1:
        return None
    nu = law.input_length
    col = np.zeros(nu)
    col[:min(taps.size, nu)] = taps[:nu]
    return np.asarray(q.to_dense(), dtype=float), sla.toeplitz(col, np.zeros(N))


def _fixed_point(law, maps: BearingMaps, r_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``law.fixed_point(maps.G, r_e)`` (the same dense solve and singularity check) with
    ``T_u`` and ``Q L r_e`` from the dense matrices of :func:`_dense_law`."""
    dense = _dense_law(law, maps.N)
    if dense is None:
        return law.fixed_point(maps.G, r_e)
    Qd, Ld = dense
    A = np.eye(Qd.shape[0]) - (Qd - Qd @ (Ld @ maps.Ge))
    cond = np.linalg.cond(A)
    if not np.isfinite(cond) or cond > 1 / np.finfo(float).eps:
        raise NumericalError(f"I - T_u is singular to working precision (condition number "
                             f"{cond:.3g}): the law has no unique fixed point")
    u_inf = np.linalg.solve(A, Qd @ (Ld @ r_e))
    return u_inf, r_e - maps.Ge @ u_inf


def _apply_law(law, E: np.ndarray) -> np.ndarray:
    """``Q L E`` column by column (the law's own update with ``u = 0``)."""
    nu = law.input_length
    return np.column_stack([law.update(np.zeros(nu), E[:, j]) for j in range(E.shape[1])])


def loop_responses(loop: BearingLoop, points: int = 2**13) -> tuple:
    """``(w, T, V)`` on the midpoint grid of :func:`frequency_noise` (computed once, reused).

    Parameters
    ----------
    loop : BearingLoop
        The loop.
    points : int, optional
        Grid points on ``[0, pi)`` (midpoints ``(i + 1/2) pi / points``).

    Returns
    -------
    w : ndarray
        Frequencies [rad/sample].
    T, V : ndarray
        Setpoint-to-displacement and setpoint-to-voltage responses at ``w``.

    Examples
    --------
    >>> from liftedilc.apps.amb.robust import bearing_loop, loop_responses
    >>> w, T, V = loop_responses(bearing_loop(), 4096)
    >>> round(float(w[0]), 7), round(float(abs(T[0])), 4)  # near DC (DC gain 1.0153)
    (0.0003835, 1.0154)
    """
    w = (np.arange(points) + 0.5) * math.pi / points

    def fr(sys):
        # Hessenberg evaluation: python-control's per-point solve is 10x slower here.
        return realization_frequency_response(realization(sys.A, sys.B, sys.C, sys.D), w)
    return w, fr(loop.setpoint_to_x), fr(loop.setpoint_to_voltage)


def frequency_noise(design, loop: BearingLoop, sigma: float = AMB_NOISE_SIGMA,
                    points: int = 2**13, *, responses: tuple | None = None) -> dict:
    """Long-trial estimate of the stationary voltage rms (frequency formula, cheap).

    Input spectrum ``sigma^2 |Q L S|^2 / (1 - |Q (1 - g L)|^2)``; voltage ``|V|^2`` times
    (input spectrum + ``sigma^2``); means over a uniform grid of ``[0, pi)``.
    ``responses``: :func:`loop_responses` of ``loop`` (computed when not given).

    Parameters
    ----------
    design : RobustDesign
        Its ``taps``, ``lead`` and ``Q_forward``.
    loop : BearingLoop
        The loop.
    sigma : float, optional
        Sensor noise rms [m].
    points : int, optional
        Grid points on ``[0, pi)``.
    responses : tuple, optional
        Precomputed :func:`loop_responses`.

    Returns
    -------
    dict
        ``"input"``, ``"voltage"`` (total) and ``"voltage_ilc"`` (the law's part) rms;
        all ``inf`` when ``|Q|^2 |1 - z T L| >= 1`` somewhere on the grid (no stationary
        state).

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=np.array([0.2]), lead=0, Q_forward=Qf)
    >>> from liftedilc.apps.amb.robust import bearing_loop, frequency_noise
    >>> f = frequency_noise(design, bearing_loop(), points=2**10)
    >>> round(f["voltage"], 3), round(f["voltage_ilc"], 4)
    (1.913, 0.0044)
    """
    w, T, V = loop_responses(loop, points) if responses is None else responses
    num, den = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    q = np.abs(sig.freqz(num, den, worN=w)[1]) ** 2
    Lw = np.exp(-1j * np.outer(w, np.arange(design.taps.size) - design.lead)) @ design.taps
    Tu = q * np.abs(1 - np.exp(1j * w) * T * Lw)
    if np.any(Tu >= 1):
        return {"input": math.inf, "voltage": math.inf, "voltage_ilc": math.inf}
    phi_u = sigma**2 * (q * np.abs(Lw) * np.abs(1 - T)) ** 2 / (1 - Tu**2)
    return {"input": float(np.sqrt(np.mean(phi_u))),
            "voltage": float(np.sqrt(np.mean(np.abs(V) ** 2 * (phi_u + sigma**2)))),
            "voltage_ilc": float(np.sqrt(np.mean(np.abs(V) ** 2 * phi_u)))}


# -----------------------------------------------------------------------------------------
# time domain, sample by sample
# -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BearingRun:
    """Trials run sample by sample: rows are trials ``0..K``.

    ``error``: true ``r - x`` on ``1..N``; ``measured``: ``r - x - n`` (what ILC sees);
    ``voltage``: applied voltage on ``-lead..N-1``; ``input``: the ILC setpoint correction.
    Returned by :func:`simulate_bearing`.

    Parameters
    ----------
    error, measured, voltage, input : ndarray
        One row per trial (see above).
    model : str
        ``"linear"`` or ``"nonlinear"``.
    projected : tuple, optional
        Trials whose input was projected onto the limits.
    current : ndarray or None, optional
        Coil control current per trial and sample.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb.robust import BearingRun
    >>> run = BearingRun(np.full((2, 4), 2.0), np.ones((2, 4)), np.zeros((2, 4)),
    ...                  np.zeros((2, 4)), "linear")
    >>> run.rms().tolist(), run.rms("measured").tolist()
    ([2.0, 2.0], [1.0, 1.0])
    """

    error: np.ndarray
    measured: np.ndarray
    voltage: np.ndarray
    input: np.ndarray
    model: str
    #: Trials whose input was projected onto the voltage limit (``voltage_limit=``).
    projected: tuple = ()
    #: Coil control current ``i_c`` at the samples ``-lead..N-1`` (``None``: not recorded).
    current: np.ndarray | None = None

    def rms(self, what: str = "error") -> np.ndarray:
        x = getattr(self, what)
        return np.sqrt(np.mean(x**2, axis=1))


def _q_filter(design, x: np.ndarray) -> np.ndarray:
    """Zero-phase Q: forward then time-reversed filtering, zero initial conditions."""
    num, den = (np.ravel(v) for v in ct.tfdata(design.Q_forward)[:2])
    y = sig.lfilter(num, den, x)
    return sig.lfilter(num, den, y[::-1])[::-1]


def law_update(design, u: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``Q (u + L e)`` written out: ``(L e)_j = sum_i taps[j - i] e_i`` on ``N + lead``.

    A design without ``Q_forward`` (a plain FIR design) gets ``u + L e``.

    Parameters
    ----------
    design : RobustDesign
        Its ``taps`` and (optionally) ``Q_forward``.
    u : ndarray
        The trial's input (``N + lead`` samples).
    e : ndarray
        The trial's measured error (``N`` samples).

    Returns
    -------
    ndarray
        The next trial's input.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.robust import law_update
    >>> fir = SimpleNamespace(taps=np.array([0.5, 0.25]))
    >>> law_update(fir, np.zeros(4), np.ones(4)).tolist()
    [0.5, 0.75, 0.75, 0.75]
    """
    c = np.convolve(np.asarray(design.taps, float), e)[: u.size]
    if getattr(design, "Q_forward", None) is None:
        return u + c
    return _q_filter(design, u + c)


def simulate_bearing(design, r: np.ndarray, trials: int, *, loop: BearingLoop | None = None,
                     nonlinear: bool = False, sigma: float = 0.0, seed: int = 0,
                     ilc_delay: int = 0, learn: bool = True,
                     params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT,
                     voltage_limit: float | None = None,
                     current_limit: float | None = None,
                     slew_limit: float | None = None) -> BearingRun:
    """Run ``trials + 1`` trials sample by sample, from ``u_0 = 0``.

    Each trial starts at rest ``lead`` samples before ``t = 0``; ``r`` is sampled at
    ``0..N`` (zero before). The plant is the loop's discrete plant (linear) or
    :class:`~liftedilc.apps.amb.AMBNonlinearPlant` (RK4 of the force law) with the nominal
    controller; white noise of standard deviation ``sigma`` is added to the measured
    displacement; the ILC signal reaches the setpoint ``ilc_delay`` samples late.
    ``learn=False`` keeps ``u = 0`` (feedback only). The update is :func:`law_update`.

    ``voltage_limit``: when the next input would make the voltage the loop's model predicts,
    ``V (r + u)`` (lifted setpoint-to-voltage map of ``loop``), exceed the limit anywhere,
    it is replaced by its Euclidean projection onto ``{u : |V (r + u)| <= limit}``
    (:func:`liftedilc.laws.constrained.project_input`, a QP). The set is convex and the
    same in every trial, and a projection is nonexpansive, so when the unconstrained fixed
    point ``u_inf`` is feasible, ``|u_(k+1) - u_inf| <= ||T_u||_2 |u_k - u_inf|``: the
    monotonic convergence of ``u`` survives. The limit holds for the model's voltage; the
    nonlinear bearing and the noise move the applied one. ``current_limit``: the same for
    the model's coil control current (:class:`~liftedilc.apps.amb.limits.LimitSet`, both
    maps in one projection). ``slew_limit``: the same for the model's voltage slew
    ``|v(t) - v(t - 1)|`` [V/sample] (the first difference of the voltage map). The run
    records the coil current ``i_c`` at every sample (``BearingRun.current``; plants
    without amplifier pole and loop delay).

    Parameters
    ----------
    design : RobustDesign
        The law (its ``taps``, ``lead`` and ``Q_forward``).
    r : ndarray
        Reference at samples ``0..N``.
    trials : int
        Learning trials after trial 0.
    loop : BearingLoop, optional
        The loop (default :func:`bearing_loop` of ``params``).
    nonlinear : bool, optional
        Run the nonlinear bearing instead of the loop's linear plant.
    sigma : float, optional
        Sensor noise rms [m].
    seed : int, optional
        Seed of the noise.
    ilc_delay : int, optional
        Samples the ILC signal arrives late.
    learn : bool, optional
        False: feedback only.
    params : AMBParameters, optional
        Parameters of the nonlinear bearing.
    dt : float, optional
        Sampling time [s].
    voltage_limit, current_limit, slew_limit : float, optional
        Limits the update is projected onto (see above).

    Returns
    -------
    BearingRun
        The trials, rows ``0..trials``.

    Raises
    ------
    ParameterError
        When ``nonlinear`` is asked for a loop with an amplifier pole or a loop delay.

    Examples
    --------
    Trial 0 (no learning yet) is the lifted loop's feedback error:

    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.apps.amb.robust import (bearing_loop, bearing_maps, feedback_error,
    ...                                        simulate_bearing)
    >>> lp = bearing_loop()
    >>> r = 1e-5 * np.sin(np.linspace(0, 2 * np.pi, 51))
    >>> run = simulate_bearing(SimpleNamespace(taps=np.array([0.2]), lead=0), r, 2, loop=lp)
    >>> run.error.shape
    (3, 50)
    >>> e0 = feedback_error(bearing_maps(lp, 50, 0), r)
    >>> bool(np.allclose(run.error[0], e0, rtol=1e-9, atol=1e-15))
    True
    >>> from liftedilc.errors import ParameterError
    >>> try:
    ...     simulate_bearing(SimpleNamespace(taps=np.array([0.2]), lead=0), r, 1,
    ...                      loop=bearing_loop(amplifier_hz=5000.0), nonlinear=True)
    ... except ParameterError as exc:
    ...     print(exc)
    the nonlinear bearing has no amplifier pole or loop delay
    """
    loop = bearing_loop(params=params, dt=dt) if loop is None else loop
    N, lead = r.size - 1, int(design.lead)
    K = as_int(trials, "trials", minimum=0)
    ilc_delay = as_int(ilc_delay, "ilc_delay", minimum=0)
    step, output, nx = _plant_model(loop, nonlinear, params, dt)
    trial = getattr(getattr(step, "__self__", None), "closed_loop_trial", None)
    Kd = loop.loop.controller
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (Kd.A, Kd.B, Kd.C, Kd.D))
    Bk, Ck, dk = Bk[:, 0], Ck[0], float(Dk[0, 0])
    rng = np.random.default_rng(seed)
    nu = N + lead
    rr = np.concatenate([np.zeros(lead), r])                 # samples -lead..N
    E, EM = np.empty((K + 1, N)), np.empty((K + 1, N))
    Vt, U = np.empty((K + 1, nu)), np.empty((K + 1, nu))
    u = np.zeros(nu)
    limit = (LimitSet(loop, rr[:nu], voltage_limit, current_limit, slew_limit)
             if any(x is not None for x in (voltage_limit, current_limit, slew_limit))
             else None)
    projected = []
    cur = np.empty((K + 1, nu)) if nx >= 3 and not (loop.amplifier_hz or loop.loop_delay) \
        else None
    for k in range(K + 1):
        noise = sigma * rng.standard_normal(nu + 1) if sigma else np.zeros(nu + 1)
        x, xc = np.zeros(nx), np.zeros(Ak.shape[0])
        y = np.empty(nu + 1)
        rho = rr[:nu] + np.concatenate([np.zeros(ilc_delay), u])[:nu]
        if trial is not None:
            # the nonlinear bearing: the whole trial in one call (the same RK4 scheme)
            try:
                y, Vt[k], ic = trial(rho, noise[:nu], (Ak, Bk, Ck, dk), first_sample=-lead)
            except PhysicalLimitError as exc:
                raise PhysicalLimitError(f"trial {k}, {exc}") from exc
            if cur is not None:
                cur[k] = ic
        for n in range(nu + 1 if trial is None else 0):
            y[n] = output(x)
            if n == nu:
                break
            ek = rho[n] - y[n] - noise[n]
            v = Ck @ xc + dk * ek
            xc = Ak @ xc + Bk * ek
            Vt[k, n] = v
            if cur is not None:
                cur[k, n] = x[2]
            try:
                x = step(x, v, 0.0)
            except PhysicalLimitError as exc:
                raise PhysicalLimitError(f"trial {k}, sample {n - lead}: {exc}") from exc
        E[k] = rr[lead + 1:] - y[lead + 1:]
        EM[k] = E[k] - noise[lead + 1:]
        U[k] = u
        if learn and k < K:                 # the update after the last trial is not run
            u = law_update(design, u, EM[k])
            if limit is not None and limit.exceeded(u):
                u = limit.project(u)
                projected.append(k + 1)
    return BearingRun(E, EM, Vt, U, "nonlinear" if nonlinear else "linear", tuple(projected),
                      cur)


def _plant_model(loop: BearingLoop, nonlinear: bool, params: AMBParameters, dt: float):
    """``(step, output, n_states)`` of the loop's discrete plant or the nonlinear bearing."""
    if nonlinear:
        if loop.amplifier_hz or loop.loop_delay:
            raise ParameterError("the nonlinear bearing has no amplifier pole or loop delay")
        plant = AMBNonlinearPlant(dataclasses.replace(
            params, mass=params.mass * loop.mass,
            resistance=params.resistance * loop.resistance), dt=dt)
        return plant.step, plant.output, 3
    pd = loop.loop.plant
    Ap, Bp, Cp = (np.asarray(M, float) for M in (pd.A, pd.B, pd.C))
    bu, cp = Bp[:, 0].copy(), Cp[0].copy()

    def step(x, v, f):
        return Ap @ x + bu * v

    def output(x):
        return float(cp @ x)
    return step, output, Ap.shape[0]


# -----------------------------------------------------------------------------------------
# the design
# -----------------------------------------------------------------------------------------
def noise_accept(loop: BearingLoop, *, sigma: float = AMB_NOISE_SIGMA,
                 limit: float = AMB_NOISE_RMS_LIMIT):
    """``accept`` callback: the frequency estimate of the voltage rms must be within limit.

    Parameters
    ----------
    loop : BearingLoop
        The nominal loop.
    sigma : float, optional
        Sensor noise rms [m].
    limit : float, optional
        Voltage rms limit [V] (default :data:`AMB_NOISE_RMS_LIMIT`).

    Returns
    -------
    callable
        ``accept(design) -> (ok, figures, reason)`` for
        :func:`~liftedilc.synthesis.robust_design.synthesize_robust_filter`.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=np.array([0.2]), lead=0, Q_forward=Qf)
    >>> from liftedilc.apps.amb.robust import bearing_loop, noise_accept
    >>> ok, figures, reason = noise_accept(bearing_loop(), limit=1.0)(design)
    >>> ok, reason
    (False, 'stationary voltage rms 1.913 V > 1 V under 1e-07 m sensor noise')
    """
    responses = loop_responses(loop)

    def accept(design):
        f = frequency_noise(design, loop, sigma, responses=responses)
        ok = f["voltage"] <= limit
        reason = "" if ok else (f"stationary voltage rms {f['voltage']:.4g} V > {limit:g} V "
                                f"under {sigma:g} m sensor noise")
        return ok, {"noise_voltage_rms_estimate": f["voltage"],
                    "noise_input_rms_estimate": f["input"]}, reason
    return accept


def design_robust_bearing(*, loops=None, causal_taps: int = ROBUST_CAUSAL_TAPS,
                          lead: int = ROBUST_LEAD, q_cutoffs_hz=ROBUST_Q_CUTOFFS_HZ,
                          band_hz=ROBUST_BAND_HZ, max_gain: float = ROBUST_MAX_GAIN,
                          q_order: int = ROBUST_Q_ORDER, sigma: float = AMB_NOISE_SIGMA,
                          noise_limit: float = AMB_NOISE_RMS_LIMIT,
                          lag_hz: float | None = UNMODELLED_LAG_HZ, grid: int = ROBUST_GRID,
                          window_N: int | None = ROBUST_WINDOW_N, window_members: int = 2,
                          ilc_delay: int = ILC_DELAY, nominal: BearingLoop | None = None,
                          dt: float = AMB_DT, uncertainty=None, progress=None):
    """Joint Q/L synthesis on the nominal closed loop, robust over the bearing's uncertainty.

    Candidates are tried from the widest cutoff down, and the first accepted one is
    returned. A candidate is accepted when its robust condition is proven, its frequency estimate of
    the noise voltage is within ``noise_limit`` and its finite-window map at ``window_N``
    is certified monotonic for the nominal loop and the ``window_members`` worst members
    (every ILC delay ``0..ilc_delay``). ``nominal``: the nominal loop (default
    :func:`bearing_loop`; give the members with :func:`bearing_members` of the same
    parameters and controller). ``uncertainty``: a prebuilt model instead of the sampled
    ``loops`` and the lag disk, e.g. the continuous box of
    :func:`~liftedilc.apps.amb.box.box_design_uncertainty` (proven as a whole).
    Returns ``(design, uncertainty, loops)``; the design's ``timings`` include the
    construction of the uncertainty (``"uncertainty"``). ``progress``: a callback naming
    each step of each candidate (see ``synthesize_robust_filter``).

    Parameters
    ----------
    loops : sequence of BearingLoop, optional
        The members (default :func:`bearing_members`).
    causal_taps, lead : int, optional
        Size of ``L``.
    q_cutoffs_hz : sequence of float, optional
        The Q cutoffs tried, widest first.
    band_hz : tuple, optional
        Task band [Hz] (the objective).
    max_gain : float, optional
        Bound on ``|L(e^{jw})|`` on the grid.
    q_order : int, optional
        Butterworth order of Q.
    sigma, noise_limit : float, optional
        Sensor noise rms [m] and the voltage rms limit [V] (:func:`noise_accept`).
    lag_hz : float or None, optional
        Corner of the unmodelled lag (None: no weight).
    grid : int, optional
        Points of the initial design grid.
    window_N : int or None, optional
        Trial length of the finite-window certificates (None: none).
    window_members : int, optional
        Worst members certified at ``window_N``.
    ilc_delay : int, optional
        Unknown ILC delay ``0..ilc_delay``.
    nominal : BearingLoop, optional
        The nominal loop.
    dt : float, optional
        Sampling time [s].
    uncertainty : sequence, optional
        A prebuilt uncertainty model.
    progress : callable, optional
        Called with a message per step.

    Returns
    -------
    design : RobustDesign
        The accepted design.
    uncertainty : tuple
        The uncertainty model it is proven over.
    loops : list of BearingLoop
        The members.

    Examples
    --------
    The shipped design takes minutes (``liftedilc synthesize`` runs it); not run here:

    >>> from liftedilc.apps.amb.robust import design_robust_bearing
    >>> design, unc, loops = design_robust_bearing()  # doctest: +SKIP
    >>> design.check.holds  # doctest: +SKIP
    True
    """
    from liftedilc.synthesis.robust_design import synthesize_robust_filter

    t0 = time.perf_counter()
    loops = bearing_members(dt=dt) if loops is None else list(loops)
    nominal = bearing_loop(dt=dt) if nominal is None else nominal
    extra = {}
    if uncertainty is not None:
        unc = tuple(uncertainty)
        # Many members (a covered box): more of them per exchange round, more rounds.
        extra = {"members_per_round": 12, "max_refinements": 12}
    else:
        unc = bearing_uncertainty(loops, lag_hz=lag_hz, dt=dt, nominal=nominal,
                                  ilc_delay=ilc_delay)
    t_unc = time.perf_counter() - t0
    design = synthesize_robust_filter(
        nominal.setpoint_to_x, dt=dt, causal_taps=causal_taps, lead=lead,
        q_cutoffs_hz=q_cutoffs_hz, band_hz=band_hz, uncertainty=unc, q_order=q_order,
        max_gain=max_gain, grid=grid, window_N=window_N, window_members=window_members,
        exhaustive=False, accept=noise_accept(nominal, sigma=sigma, limit=noise_limit),
        progress=progress, **extra)
    design.timings["uncertainty"] = t_unc
    return design, unc, loops


def delayed_maps(maps: BearingMaps, delay: int) -> BearingMaps:
    """The same loop with the ILC signal ``delay`` samples late (rows of ``G`` shifted).

    Parameters
    ----------
    maps : BearingMaps
        The loop's maps.
    delay : int
        Samples of ILC delay.

    Returns
    -------
    BearingMaps
        ``G Z`` and ``V Z`` with ``Z`` the ``delay``-sample shift (``maps`` itself for 0).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb.robust import bearing_loop, bearing_maps, delayed_maps
    >>> m = bearing_maps(bearing_loop(), 20, 0)
    >>> d = delayed_maps(m, 1)
    >>> bool(np.array_equal(d.G[:, :-1], m.G[:, 1:])), bool(np.all(d.G[:, -1] == 0))
    (True, True)
    """
    if delay == 0:
        return maps
    nu = maps.G.shape[0]
    Z = np.eye(nu, k=-delay)
    return BearingMaps(maps.N, maps.lead, maps.G @ Z, maps.V @ Z, maps.Se)


def feedback_error(maps: BearingMaps, r: np.ndarray) -> np.ndarray:
    """``r_e``: the error of the loop without ILC on ``1..N`` (setpoint ``r``, zero before 0).

    Parameters
    ----------
    maps : BearingMaps
        The loop's maps.
    r : ndarray
        Reference at samples ``0..N``.

    Returns
    -------
    ndarray
        ``N`` samples.

    Examples
    --------
    A constant setpoint settles to the loop's DC error ``1 - T(1)`` (``T(1) = 1.0153``):

    >>> import numpy as np
    >>> from liftedilc.apps.amb.robust import bearing_loop, bearing_maps, feedback_error
    >>> e = feedback_error(bearing_maps(bearing_loop(), 1000, 0), np.ones(1001))
    >>> round(float(e[-1]), 4)
    -0.0153
    """
    rho = np.concatenate([np.zeros(maps.lead), r[:-1]])
    return r[1:] - maps.Ge @ rho


def certify_members(design, loops, *, N: int = 1000, ilc_delay: int = ILC_DELAY) -> list:
    """Certificates of the finite-window map ``T_u = Q (I - L G_e)`` at ``N``.

    For every loop given and every ILC delay ``0..ilc_delay``; returns
    ``[(label, Certificate)]``. The maps are built by
    :func:`liftedilc.laws.q_filtered.q_filtered_map` (the law's ``T_u`` as a structured
    operator: ``certify`` makes its own method choice, the dense SVD up to its dense limit,
    the structured bound above it).

    Parameters
    ----------
    design : RobustDesign
        Its ``taps``, ``lead`` and ``Q_forward``.
    loops : sequence of BearingLoop
        The loops certified.
    N : int, optional
        Trial length.
    ilc_delay : int, optional
        ILC delays ``0..ilc_delay``, each certified.

    Returns
    -------
    list of tuple
        ``(label, Certificate)`` per loop and delay.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=np.array([0.2]), lead=0, Q_forward=Qf)
    >>> from liftedilc.apps.amb.robust import bearing_loop, certify_members
    >>> certs = certify_members(design, [bearing_loop()], N=50, ilc_delay=1)
    >>> [(label, c.verdict) for label, c in certs]
    [('mass x1, R x1', 'monotonic'), ('mass x1, R x1, ILC delay 1', 'monotonic')]
    """
    from liftedilc.certification import certify
    from liftedilc.laws.q_filtered import q_filtered_map

    out = []
    nu = N + design.lead
    for lp in loops:
        g = np.asarray(lift(lp.setpoint_to_x, nu, shift=1).column, float)
        for d in range(ilc_delay + 1):
            T = q_filtered_map(design.taps, design.lead, design.Q_forward, g, N, delay=d)
            lab = lp.label + (f", ILC delay {d}" if d else "")
            out.append((lab, certify(T, label=f"robust Q-filtered ILC, T_u at N = {N}: {lab}",
                                     store_inputs=False)))
    return out


def noise_validation(design, *, N: int = 1000, sigma: float = AMB_NOISE_SIGMA,
                     trials: int = 50, skip: int = 10, seed: int = 1,
                     loop: BearingLoop | None = None) -> dict:
    """Stationary noise figures, lifted (Lyapunov) and by a noisy time-domain run (r = 0).

    The simulated rms pools trials ``skip..trials`` (the transient from ``u_0 = 0`` has
    decayed by then: the input map contracts at least by the robust bound per trial).
    ``loop``: the nominal loop (default :func:`bearing_loop`).

    Parameters
    ----------
    design : RobustDesign
        The law (its ``law(N)``, ``taps``, ``lead``, ``Q_forward``).
    N : int, optional
        Trial length.
    sigma : float, optional
        Sensor noise rms [m].
    trials, skip : int, optional
        Trials simulated, and the first one pooled.
    seed : int, optional
        Seed of the noise.
    loop : BearingLoop, optional
        The nominal loop.

    Returns
    -------
    dict
        ``"lifted"``, ``"frequency"`` and ``"simulated"`` rms figures, and the run's
        ``sigma``, ``trials``, ``skip``.

    Examples
    --------
    The simulated voltage rms is near the lifted (exact stationary) one:

    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=np.array([0.2]), lead=0, Q_forward=Qf,
    ...                          law=lambda N: QFilteredLaw(design.taps, 0, N, Q=Qf,
    ...                                                     zero_phase=True))
    >>> from liftedilc.apps.amb.robust import bearing_loop, noise_validation
    >>> v = noise_validation(design, N=50, trials=5, skip=2, loop=bearing_loop())
    >>> round(v["lifted"]["voltage"], 3), round(v["simulated"]["voltage"], 3)
    (1.903, 1.825)
    """
    loop = bearing_loop() if loop is None else loop
    maps = bearing_maps(loop, N, design.lead)
    lifted = noise_figures(design.law(N), maps, sigma)
    freq = frequency_noise(design, loop, sigma)
    run = simulate_bearing(design, np.zeros(N + 1), trials, loop=loop, sigma=sigma, seed=seed)
    tail = slice(skip, trials + 1)
    sim = {"voltage": float(np.sqrt(np.mean(run.voltage[tail] ** 2))),
           "input": float(np.sqrt(np.mean(run.input[tail] ** 2))),
           "error": float(np.sqrt(np.mean(run.error[tail] ** 2)))}
    return {"sigma": sigma, "lifted": dict(lifted.rms), "frequency": freq, "simulated": sim,
            "trials": trials, "skip": skip}


def tracking_validation(design, *, N: int = 1000, amplitude: float = AMB_REFERENCE_AMPLITUDE,
                        sigma: float = AMB_NOISE_SIGMA, trials: int = 30, seed: int = 2,
                        noise_floor: float | None = None, loop: BearingLoop | None = None,
                        params: AMBParameters = AMB_DEFAULT,
                        voltage_limit: float | None = None,
                        current_limit: float | None = None, enforce_current: bool = True,
                        slew_limit: float | None = None) -> dict:
    """30 trials on the nonlinear bearing with sensor noise; the converged error, lifted.

    ``noise_floor``: the stationary rms of the true error under noise alone (lifted);
    computed when not given. ``loop``, ``params``: the nominal loop and the parameters of
    the nonlinear bearing (defaults: the rig's). ``voltage_limit``: project each update
    onto the model's voltage limit (:func:`simulate_bearing`; ``"projected_trials"``).
    ``current_limit``: ``|i_c|`` limit (default the bias ``i0``: unipolar coils), enforced
    the same way when ``enforce_current``. ``slew_limit``: ``|v(t) - v(t - 1)|`` [V/sample],
    enforced the same way when given. ``"limits"``: per trial, peak voltage, slew,
    peak coil current and the margin to the bias, checked on the nonlinear run
    (:func:`~liftedilc.apps.amb.limits.trial_limits`).

    Parameters
    ----------
    design : RobustDesign
        The law.
    N : int, optional
        Trial length.
    amplitude : float, optional
        Reference amplitude [m].
    sigma : float, optional
        Sensor noise rms [m].
    trials : int, optional
        Learning trials.
    seed : int, optional
        Seed of the noise.
    noise_floor : float, optional
        Stationary error rms under noise alone.
    loop : BearingLoop, optional
        The nominal loop.
    params : AMBParameters, optional
        The nonlinear bearing's parameters.
    voltage_limit, current_limit, slew_limit : float, optional
        Limits (see above).
    enforce_current : bool, optional
        Project onto the current limit.

    Returns
    -------
    dict
        Error rms per trial, the improvement, peaks, the limits per trial, the lifted fixed
        point's error and ``"runs"`` (the nonlinear and linear :class:`BearingRun`).

    Examples
    --------
    >>> from liftedilc.laws.q_filtered import QFilteredLaw
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from liftedilc.synthesis.robust_design import zero_phase_butterworth
    >>> Qf, _ = zero_phase_butterworth(2, 300.0, dt=1e-5)
    >>> design = SimpleNamespace(taps=np.array([0.2]), lead=0, Q_forward=Qf,
    ...                          law=lambda N: QFilteredLaw(design.taps, 0, N, Q=Qf,
    ...                                                     zero_phase=True))
    >>> from liftedilc.apps.amb.robust import bearing_loop, tracking_validation
    >>> t = tracking_validation(design, N=50, trials=3, loop=bearing_loop())
    >>> t["current_limit"], t["within_limits_learned"]
    (2.5, True)
    >>> round(t["feedback_error_rms"] * 1e6, 2), round(t["feedback_error_rms_lifted"] * 1e6, 2)
    (2.31, 2.31)
    """
    from liftedilc.apps.amb.signals import paper_harmonic_reference

    loop = bearing_loop() if loop is None else loop
    maps = bearing_maps(loop, N, design.lead)
    r = paper_harmonic_reference(N, dt=loop.loop.dt, amplitude=amplitude)
    law = design.law(N)
    r_e = feedback_error(maps, r)
    u_inf, e_inf = _fixed_point(law, maps, r_e)
    if noise_floor is None:
        noise_floor = noise_figures(law, maps, sigma).rms["error"]
    i_max = params.i0 if current_limit is None else current_limit
    shrink = 1.0 - LIMIT_MODEL_MARGIN
    nl = simulate_bearing(design, r, trials, loop=loop, nonlinear=True, sigma=sigma,
                          seed=seed, params=params, dt=loop.loop.dt,
                          voltage_limit=None if voltage_limit is None
                          else shrink * voltage_limit,
                          current_limit=shrink * i_max if enforce_current else None,
                          slew_limit=None if slew_limit is None else shrink * slew_limit)
    limits = trial_limits(nl, i0=params.i0, current_limit=i_max,
                          voltage_limit=voltage_limit, slew_limit=slew_limit)
    lin = simulate_bearing(design, r, trials, loop=loop)
    rms = nl.rms("error")
    return {"amplitude": amplitude, "feedback_error_rms": float(rms[0]),
            "final_error_rms": float(rms[-1]), "error_rms": rms.tolist(),
            "improvement": float(rms[0] / rms[-1]), "noise_floor_rms": float(noise_floor),
            "peak_voltage": float(np.max(np.abs(nl.voltage))),
            "peak_voltage_trial": int(np.argmax(np.max(np.abs(nl.voltage), axis=1))),
            "peak_voltage_feedback": float(np.max(np.abs(nl.voltage[0]))),
            "peak_voltage_final": float(np.max(np.abs(nl.voltage[-1]))),
            "peak_input": float(np.max(np.abs(nl.input))),
            "projected_trials": list(nl.projected),
            "limits": limits, "current_limit": i_max, "bias": params.i0,
            "peak_current": max(x.get("peak_current", 0.0) for x in limits),
            "peak_current_learned": max((x.get("peak_current", 0.0) for x in limits[1:]),
                                        default=0.0),
            "within_limits_learned": all(x["within"] for x in limits[1:]),
            "e_inf_rms_fixed_point": float(np.sqrt(np.mean(e_inf**2))),
            "u_inf_peak": float(np.max(np.abs(u_inf))),
            "e_inf_rms_linear_simulation": float(lin.rms("error")[-1]),
            "feedback_error_rms_lifted": float(np.sqrt(np.mean(r_e**2))),
            "runs": {"nonlinear": nl, "linear": lin}}


__all__ = ["AMB_REFERENCE_AMPLITUDE", "AMB_VOLTAGE_LIMIT", "AMB_NOISE_RMS_LIMIT",
           "AMB_NOISE_SIGMA", "LIMIT_MODEL_MARGIN", "MASS_RANGE", "RESISTANCE_RANGE",
           "AMPLIFIER_HZ", "LOOP_DELAY",
           "ILC_DELAY", "UNMODELLED_LAG_HZ", "ROBUST_CAUSAL_TAPS", "ROBUST_LEAD",
           "ROBUST_Q_ORDER", "ROBUST_Q_CUTOFFS_HZ", "ROBUST_BAND_HZ", "ROBUST_MAX_GAIN",
           "ROBUST_GRID", "ROBUST_WINDOW_N", "WEIGHT_GRID", "loop_responses", "BearingLoop",
           "bearing_loop", "bearing_members", "flexible_plant",
           "lag_weight", "closed_loop_weight", "bearing_uncertainty", "BearingMaps",
           "bearing_maps", "noise_figures", "frequency_noise", "BearingRun", "law_update",
           "simulate_bearing", "noise_accept", "design_robust_bearing", "delayed_maps",
           "feedback_error", "certify_members", "noise_validation", "tracking_validation"]
