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
import math
import time
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int, as_positive
from liftedilc.errors import ParameterError, PhysicalLimitError, UnstableLoopError
from liftedilc.lifting import discretize, lift
from liftedilc.loops import InnerLoop, inner_loop
from liftedilc.noise import NoiseResult, stationary_noise
from liftedilc.operators.frequency import realization_frequency_response
from liftedilc.operators.statespace import realization
from liftedilc.robust import _cell_upper, factor, one_minus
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

    ``loop.system``: inputs ``[rho, w, d]``, outputs ``[y, v]`` (discrete).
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
    """
    dt = as_positive(dt, "dt")
    loop_delay = as_int(loop_delay, "loop_delay", minimum=0)
    fb = amb_feedback(params, dt=dt) if feedback is None else feedback
    p = dataclasses.replace(params, mass=params.mass * as_positive(mass, "mass"),
                            resistance=params.resistance * as_positive(resistance,
                                                                       "resistance"))
    P = amb_linear_model(p) if mode is None else flexible_plant(p, mode)
    if sensor_gain != 1.0:
        P = ct.ss(P.A, P.B, as_positive(sensor_gain, "sensor_gain") * np.asarray(P.C), P.D)
    if amplifier_hz is not None:
        wa = 2 * math.pi * as_positive(amplifier_hz, "amplifier_hz")
        amp = ct.ss([[-wa]], [[wa, 0.0]], [[1.0], [0.0]], [[0.0, 0.0], [0.0, 1.0]])
        P = P * amp
    Pd = discretize(P, dt=dt)
    if loop_delay:
        z = ct.ss(ct.tf([1.0], [1.0] + [0.0] * loop_delay, dt))
        Pd = Pd * ct.append(z, ct.ss([], [], [], [[1.0]], dt))
    label = _label(mass, resistance, amplifier_hz, loop_delay, sensor_gain, mode)
    try:
        loop = inner_loop(Pd, fb.discrete if hasattr(fb, "discrete") else fb, dt=dt)
    except UnstableLoopError as exc:
        raise UnstableLoopError(f"{label}: the inner loop is unstable ({exc}); learning is "
                                "not certified on it") from exc
    return BearingLoop(label, float(mass), float(resistance), amplifier_hz, loop_delay, loop,
                       float(sensor_gain), mode)


def bearing_members(*, masses=(MASS_RANGE[0], 1.0, MASS_RANGE[1]),
                    resistances=(RESISTANCE_RANGE[0], 1.0, RESISTANCE_RANGE[1]),
                    amplifier_hz: float | None = AMPLIFIER_HZ, loop_delay: int = LOOP_DELAY,
                    params: AMBParameters = AMB_DEFAULT, dt: float = AMB_DT,
                    feedback=None) -> list:
    """Every grid point of the mass x R box, with and without the amplifier pole and delay.

    The nominal loop (mass x1, R x1, nothing added) is excluded (it is the nominal plant).
    ``feedback``: the nominal controller (default :func:`amb_feedback` of ``params``).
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
    """
    x = np.asarray(omega, dtype=float) / (2 * math.pi * lag_hz * dt)
    return x / np.sqrt(1 + x * x)


def closed_loop_weight(loops, *, lag_hz: float = UNMODELLED_LAG_HZ, dt: float = AMB_DT,
                       grid: int = WEIGHT_GRID) -> MultiplicativeWeight:
    """Table weight bounding ``|S| w / (1 - |T| w)`` over every loop, rigorously per cell.

    On the FFT grid ``w_i = 2 pi i / M`` each cell ``|w - w_i| <= pi/M`` gets the bound
    with ``|S|``, ``|T|`` replaced by their rigorous cell upper bounds
    (:func:`liftedilc.robust._cell_upper`) and ``w`` by its value at the cell's upper end;
    between two table points the weight takes the larger value, which covers both cells.

    Raises
    ------
    ParameterError
        When ``|T| w >= 1`` on some cell: the small-gain condition fails, the perturbed
        loop may be unstable and the disk says nothing.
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
        Tu = _cell_upper(T, T.values(Mi), Mi)
        Su = _cell_upper(S, S.values(Mi), Mi)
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
    """``(InputDelay, ParametricSet of the loops, closed-loop weight)`` for the robust check."""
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
    ``n(-lead..N)`` to the measured error on ``1..N`` (``N x (N_u + 1)``).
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
    """The lifted maps of one loop on the window (see :class:`BearingMaps`)."""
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
    """
    Tu = law.trial_maps(maps.G).input
    nu = maps.G.shape[0]
    B = _apply_law(law, maps.Se)
    Vn = -np.hstack([maps.V, np.zeros((nu, 1))])
    En = np.hstack([maps.Ge, np.zeros((maps.N, 1))])
    return stationary_noise(Tu, B, sigma, outputs={
        "voltage": (maps.V, Vn), "error": (-maps.Ge, En),
        "voltage (feedback only)": (np.zeros((nu, nu)), Vn)})


def _apply_law(law, E: np.ndarray) -> np.ndarray:
    """``Q L E`` column by column (the law's own update with ``u = 0``)."""
    nu = law.input_length
    return np.column_stack([law.update(np.zeros(nu), E[:, j]) for j in range(E.shape[1])])


def loop_responses(loop: BearingLoop, points: int = 2**13) -> tuple:
    """``(w, T, V)`` on the midpoint grid of :func:`frequency_noise` (computed once, reused)."""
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
    """``accept`` callback: the frequency estimate of the voltage rms must be within limit."""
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
    """The same loop with the ILC signal ``delay`` samples late (rows of ``G`` shifted)."""
    if delay == 0:
        return maps
    nu = maps.G.shape[0]
    Z = np.eye(nu, k=-delay)
    return BearingMaps(maps.N, maps.lead, maps.G @ Z, maps.V @ Z, maps.Se)


def feedback_error(maps: BearingMaps, r: np.ndarray) -> np.ndarray:
    """``r_e``: the error of the loop without ILC on ``1..N`` (setpoint ``r``, zero before 0)."""
    rho = np.concatenate([np.zeros(maps.lead), r[:-1]])
    return r[1:] - maps.Ge @ rho


def certify_members(design, loops, *, N: int = 1000, ilc_delay: int = ILC_DELAY) -> list:
    """Certificates of the finite-window map ``T_u = Q (I - L G_e)`` at ``N`` (dense SVD).

    For every loop given and every ILC delay ``0..ilc_delay``; returns
    ``[(label, Certificate)]``. The maps are built by
    :func:`liftedilc.synthesis.robust_design.window_map` (the law's ``T_u``, dense).
    """
    from liftedilc.certification import certify
    from liftedilc.synthesis.robust_design import window_map

    out = []
    nu = N + design.lead
    for lp in loops:
        g = np.asarray(lift(lp.setpoint_to_x, nu, shift=1).column, float)
        for d in range(ilc_delay + 1):
            T = window_map(design.taps, design.lead, design.Q_forward, g, N, d)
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
    """
    from liftedilc.apps.amb.signals import paper_harmonic_reference

    loop = bearing_loop() if loop is None else loop
    maps = bearing_maps(loop, N, design.lead)
    r = paper_harmonic_reference(N, dt=loop.loop.dt, amplitude=amplitude)
    law = design.law(N)
    r_e = feedback_error(maps, r)
    u_inf, e_inf = law.fixed_point(maps.G, r_e)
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
