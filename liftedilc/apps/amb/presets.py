"""The paper scenario presets: as published, and a working physical design.

Two presets (:func:`load_preset`), both on the AMB default parameters
(:data:`~liftedilc.apps.amb.model.AMB_DEFAULT`, Ts = 1e-5 s, N = 1000, t in [0, 0.01] s):

``tang2019-published``
    The paper's numbers as printed (Sec. 6): current-iteration law with
    ``P(s) = 1.5 + 2.5/s`` (the only feedback) and ``Q(s) = 0.5 + 1/s``, both discretized by
    Tustin, the ILC on the voltage; ESO gain ``L = [-547.2, -340, -40, -60]^T`` for the
    continuous observer (Eq. 14); compensation ``T = Theta1^-1 Theta2`` (Eq. 33). None of it
    works on a physical bearing: :func:`audit_published` measures why (unstable loop,
    non-Hurwitz observer, unattainable ``R < 1``, a trial map with ``rho(T) = 1 - 3e-13``).
    ``Scenario.observer`` is ``None`` (the gain is rejected) and ``scheme("composite")``
    raises :class:`~liftedilc.errors.ObserverError`; ``trial_map("classical", check=False)``
    gives the lifted map of the paper's P, Q on the raw plant.

``tang2019-physical``
    A working design (``docs/paper-corrections.md``, section 9): inner loop with all five
    closed-loop poles at -2000 1/s (:func:`~liftedilc.apps.amb.amb_feedback`, Tustin), ILC
    on the closed loop's setpoint with ``Q_L = (G_c^T G_c + beta I)^-1 G_c^T``,
    ``beta = 1e-4``, ``P = 0`` (norm-optimal ILC with ``we = 1``, ``wdu = beta``; dense at
    N = 1000, it is non-causal); the trial map ``T = I - G_c Q_L = beta (G_c G_c^T +
    beta I)^-1`` has ``||T||_2 <= 1``. ESO with discrete poles
    ``exp(-Ts {R/Ls, 4000, 5000, 6000})`` (predictor form, filtered estimate), compensation
    ``T_f(s) = -(R + Ls s/(tau s + 1))/ki`` with ``tau = 5e-5`` s.

A :class:`Scenario` holds everything (plant parameters, ``dt``, ``N``, feedback, law,
observer, compensation, references, disturbance) and builds the two schemes:
``scenario.scheme("classical" | "composite")`` and ``scenario.trial_map(...)`` (a
:class:`~liftedilc.trialmap.TrialMap` exposing ``T`` and ``F_d``).

:func:`reproduce_report_text` is the text of ``liftedilc reproduce``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import KW_ONLY, dataclass, field
from types import MappingProxyType

import control as ct
import numpy as np
import scipy.linalg as sla

from liftedilc._validate import check_choice
from liftedilc.apps.amb.model import AMB_DEFAULT, AMBParameters, amb_linear_model
from liftedilc.errors import (
    InvalidChoiceError,
    ObserverError,
    ParameterError,
    PhysicalLimitError,
    UnstableLoopError,
)
from liftedilc.laws import CurrentIterationLaw, NormOptimalLaw, current_iteration_law
from liftedilc.lifting import sampling_zeros
from liftedilc.loops import FeedbackDesign, InnerLoop, inner_loop
from liftedilc.observers import ESO, augmented_plant, validate_gain
from liftedilc.operators import as_operator, to_dense
from liftedilc.simulate import TrialHistory, simulate_lifted, simulate_time_domain
from liftedilc.trialmap import Compensation, ILCScheme, TrialMap

from .design import (
    DEFAULT_TAU,
    AMBNonlinearPlant,
    amb_compensation_gain,
    amb_eso,
    amb_feedback,
)
from .signals import PaperDisturbance, paper_harmonic_reference, paper_step_reference

PRESET_NAMES = ("tang2019-published", "tang2019-physical")
SCHEMES = ("classical", "composite")

#: The paper's printed values (Sec. 6).
PAPER_P = (1.5, 2.5)          # P(s) = 1.5 + 2.5/s
PAPER_Q = (0.5, 1.0)          # Q(s) = 0.5 + 1/s
PAPER_L = (-547.2, -340.0, -40.0, -60.0)

#: Trials reported by the paper's figures.
REPORT_TRIALS = (2, 5, 10, 30)

#: Reference amplitudes [m] at which the nonlinear force law is compared with the linear model.
NONLINEAR_AMPLITUDES = (1e-6, 1e-5, 3e-5, 0.5e-3)

#: Regularization of the physical preset's learning filter.
PHYSICAL_BETA = 1e-4


@dataclass(frozen=True, eq=False)
class Scenario:
    """One paper scenario: plant, loop, law, observer, compensation and signals.

    Built by :func:`load_preset` and :func:`build_scenario`; the fields are its attributes.

    Parameters
    ----------
    name, description : str
        The preset's name and a sentence on what it is.
    params : AMBParameters
        Bearing parameters (the plant is :func:`~liftedilc.apps.amb.amb_linear_model` of them).
    dt : float
        Sample time [s].
    N : int
        Samples per trial (``t = dt * (0..N)``).
    trials : int
        Number of learning trials simulated by default (30, as in the paper).
    feedback : FeedbackDesign or None
        Inner feedback (``None``: the paper's P is the only feedback).
    law : CurrentIterationLaw
        ``u_k = u_{k-1} + P e_k + Q e_{k-1}``.
    ilc_input : str
        ``"setpoint"`` (ILC corrects the inner loop's setpoint) or ``"voltage"``.
    observer : ESO or None
        The ESO, or ``None`` when the given gain is rejected (published preset).
    observer_gain : tuple or None
        The gain as given, when not designed by the toolkit (published: the paper's L).
    observer_error : str or None
        Why the observer is unavailable (the :class:`ObserverError` message).
    compensation : Compensation
        The compensation gain ``T_f`` of the composite scheme.
    references : mapping of str to ndarray
        ``"step"`` and ``"harmonic"``, sampled at ``0..N`` (read-only arrays).
    disturbance : PaperDisturbance
        The paper's disturbance ``d_k(t)`` (times the scenario's amplitude).
    published : bool
        True for the paper's numbers as printed.
    notes : tuple of str
        Provenance and caveats.

    Examples
    --------
    >>> from liftedilc.apps.amb import load_preset
    >>> sc = load_preset("tang2019-physical")
    >>> sc.name, sc.references["step"].shape, sc.published
    ('tang2019-physical', (1001,), False)
    """

    name: str
    description: str
    params: AMBParameters
    _: KW_ONLY
    dt: float
    N: int
    trials: int
    feedback: FeedbackDesign | None
    law: CurrentIterationLaw
    ilc_input: str
    observer: ESO | None
    observer_gain: tuple | None
    observer_error: str | None
    compensation: Compensation
    references: MappingProxyType
    disturbance: PaperDisturbance
    published: bool
    notes: tuple = field(default_factory=tuple)

    def plant(self) -> ct.StateSpace:
        """The continuous linear AMB (inputs ``[u, F_s]``, output ``x``)."""
        return amb_linear_model(self.params)

    def plant_variant(self, *, mass: float = 1.0, resistance: float = 1.0) -> ct.StateSpace:
        """The linear AMB with its mass and coil resistance scaled by these factors.

        The members of a robust synthesis' plant set; ``plant_variant()`` is :meth:`plant`.

        Examples
        --------
        >>> from liftedilc.apps.amb import load_preset
        >>> sc = load_preset("tang2019-physical")
        >>> heavy = sc.plant_variant(mass=2.0)
        >>> float(heavy.B[1, 1] / sc.plant().B[1, 1])     # 1/m in the force input
        0.5
        """
        if mass == 1.0 and resistance == 1.0:
            return self.plant()
        for name, f in (("mass", mass), ("resistance", resistance)):
            if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f < math.inf:
                raise ParameterError(f"{name} factor must be a finite number > 0, got {f!r}")
        p = dataclasses.replace(self.params, mass=self.params.mass * mass,
                                resistance=self.params.resistance * resistance)
        return amb_linear_model(p)

    def inner_loop(self, plant: ct.StateSpace | None = None) -> InnerLoop:
        """The scenario's inner feedback closed around ``plant`` (default :meth:`plant`).

        Raises :class:`~liftedilc.errors.UnstableLoopError` when that loop is unstable.
        """
        return inner_loop(self.plant() if plant is None else plant, self.feedback, dt=self.dt)

    def times(self) -> np.ndarray:
        """Sample instants ``0..N`` (the reference grid)."""
        return self.dt * np.arange(self.N + 1)

    def reference(self, name: str) -> np.ndarray:
        """The reference ``name`` (``"step"`` or ``"harmonic"``) sampled at ``0..N``."""
        check_choice(name, "reference", tuple(self.references))
        return self.references[name]

    def scheme(self, kind: str = "composite") -> ILCScheme:
        """The classical or composite :class:`~liftedilc.trialmap.ILCScheme`."""
        check_choice(kind, "kind", SCHEMES)
        obs = comp = None
        if kind == "composite":
            if self.observer is None:
                raise ObserverError(f"preset {self.name!r} has no working observer: "
                                    f"{self.observer_error}")
            if self.compensation.kind == "exact":
                raise InvalidChoiceError(
                    f"preset {self.name!r}: the compensation of Eq. 33 is improper and cannot "
                    "run in real time")
            obs, comp = self.observer, self.compensation
        fb = self.feedback.discrete if self.feedback is not None else None
        return ILCScheme(plant=self.plant(), dt=self.dt, N=self.N, law=self.law, feedback=fb,
                         observer=obs, compensation=comp, ilc_input=self.ilc_input,
                         name=f"{self.name} {kind}")

    def trial_map(self, kind: str = "composite", *, check: bool = True) -> TrialMap:
        """The lifted trial map of ``scheme(kind)`` (``check=False`` skips the stability test)."""
        return self.scheme(kind).trial_map(check=check)

    def simulate(self, kind: str, reference: str, *, method: str = "lifted",
                 trials: int | None = None, disturbance: bool = True,
                 model: str = "linear") -> TrialHistory:
        """Run the trials of one scheme on one reference (lifted or time domain)."""
        check_choice(method, "method", ("lifted", "time"))
        r = self.reference(reference)
        d = self.disturbance if disturbance else None
        K = self.trials if trials is None else trials
        if method == "lifted":
            return simulate_lifted(_cached_map(self, kind), r, d, K)
        plant_model = None if model == "linear" else AMBNonlinearPlant(self.params, dt=self.dt)
        return simulate_time_domain(self.scheme(kind), r, d, K, plant_model=plant_model)


@functools.lru_cache(maxsize=8)
def _cached_map(scenario: Scenario, kind: str) -> TrialMap:
    return scenario.trial_map(kind)


def _references(N: int, dt: float) -> MappingProxyType:
    refs = {"step": paper_step_reference(N, dt=dt),
            "harmonic": paper_harmonic_reference(N, dt=dt)}
    for v in refs.values():
        v.setflags(write=False)
    return MappingProxyType(refs)


def _published(params: AMBParameters, dt: float, N: int) -> Scenario:
    P = ct.tf([PAPER_P[0], PAPER_P[1]], [1.0, 0.0])
    Q = ct.tf([PAPER_Q[0], PAPER_Q[1]], [1.0, 0.0])
    law = current_iteration_law(P, Q, N, dt=dt, method="tustin")
    aug = augmented_plant(amb_linear_model(params))
    try:
        validate_gain(aug.A, aug.C, PAPER_L, domain="continuous")
        err = None
    except ObserverError as exc:
        err = str(exc)
    return Scenario(
        name="tang2019-published",
        description="Tang et al. (2019) Sec. 6 as printed: P(s) = 1.5 + 2.5/s, "
                    "Q(s) = 0.5 + 1/s (Tustin), L = [-547.2, -340, -40, -60]^T, "
                    "T = Theta1^-1 Theta2 (Eq. 33); no other feedback",
        params=params, dt=dt, N=N, trials=30, feedback=None, law=law, ilc_input="voltage",
        observer=None, observer_gain=PAPER_L, observer_error=err,
        compensation=amb_compensation_gain("exact", params, dt=dt),
        references=_references(N, dt), disturbance=PaperDisturbance(1.0), published=True,
        notes=("The paper gives no bearing parameters; the AMrotor default preset is used.",
               "P is the only real-time feedback and does not stabilize the bearing.",
               "The observer gain is for the continuous observer (Eq. 14) and is rejected.",
               "Eq. 33 is improper and has the wrong sign; it has no real-time form."))


def _physical(params: AMBParameters, dt: float, N: int, *, wc: float = 2000.0,
              beta: float = PHYSICAL_BETA, tau: float = DEFAULT_TAU) -> Scenario:
    fb = amb_feedback(params, dt=dt, wc=wc)
    loop = inner_loop(amb_linear_model(params), fb, dt=dt)
    Gc = loop.maps(N).y_setpoint
    QL = NormOptimalLaw(we=1.0, wdu=beta).learning_matrix(Gc)
    QL.setflags(write=False)
    law = CurrentIterationLaw(P=None, Q=QL)
    eso = amb_eso(params, dt=dt)
    return Scenario(
        name="tang2019-physical",
        description=f"working design: inner loop with all poles at -{wc:g} 1/s (Tustin), "
                    f"ILC on the setpoint with Q_L = (Gc^T Gc + {beta:g} I)^-1 Gc^T, P = 0; "
                    "ESO poles exp(-Ts {R/Ls, 4000, 5000, 6000}); "
                    f"T_f(s) = -(R + Ls s/({tau:g} s + 1))/ki",
        params=params, dt=dt, N=N, trials=30, feedback=fb, law=law, ilc_input="setpoint",
        observer=eso, observer_gain=None, observer_error=None,
        compensation=amb_compensation_gain("filtered", params, dt=dt, tau=tau),
        references=_references(N, dt), disturbance=PaperDisturbance(1.0), published=False,
        notes=("Bearing parameters: AMrotor default preset (R = 1 ohm assumed).",
               "The 0.5 mm step is 64 % of the 0.78 mm air gap: far outside the linear range.",
               "The paper's disturbance is tiny for this bearing: its effect is nanometres."))


def build_scenario(preset: str, *, params: AMBParameters = AMB_DEFAULT, dt: float = 1e-5,
                   N: int = 1000, trials: int = 30, disturbance_amplitude: float = 1.0,
                   **design) -> Scenario:
    """A preset rebuilt with other bearing parameters, trial, design knobs and disturbance.

    ``design`` (physical preset only): ``wc`` (inner-loop poles at ``-wc``), ``beta``
    (regularization of ``Q_L``), ``tau`` (time constant of ``T_f``).

    Raises
    ------
    InvalidChoiceError
        For an unknown preset or design knob, or design knobs on the published preset.

    Examples
    --------
    >>> from liftedilc.apps.amb.presets import build_scenario
    >>> sc = build_scenario("tang2019-physical", N=200, wc=2500.0)
    >>> sc.N, float(sc.feedback.target_poles[0].real)
    (200, -2500.0)
    """
    check_choice(preset, "preset", PRESET_NAMES)
    unknown = sorted(set(design) - {"wc", "beta", "tau"})
    if unknown:
        raise InvalidChoiceError(f"unknown design knob(s) {unknown}; valid: 'wc', 'beta', "
                                 "'tau'")
    if preset == "tang2019-published":
        if design:
            raise InvalidChoiceError("design knobs (wc, beta, tau) apply to the physical "
                                     f"preset only, got {sorted(design)}")
        sc = _published(params, dt, N)
    else:
        sc = _physical(params, dt, N, **design)
    return dataclasses.replace(sc, trials=trials,
                               disturbance=PaperDisturbance(disturbance_amplitude))


@functools.lru_cache(maxsize=4)
def _load(name: str) -> Scenario:
    dt, N = 1e-5, 1000
    if name == "tang2019-published":
        return _published(AMB_DEFAULT, dt, N)
    return _physical(AMB_DEFAULT, dt, N)


def load_preset(name: str) -> Scenario:
    """One of :data:`PRESET_NAMES` as a :class:`Scenario` (built once, then cached).

    Parameters
    ----------
    name : str
        ``"tang2019-published"`` or ``"tang2019-physical"``.

    Returns
    -------
    Scenario
        The preset at ``dt = 1e-5`` s, ``N = 1000`` (:func:`build_scenario` for others).

    Raises
    ------
    InvalidChoiceError
        For a name not in :data:`PRESET_NAMES` (the message lists them).

    Examples
    --------
    >>> from liftedilc.apps.amb import load_preset
    >>> sc = load_preset("tang2019-physical")
    >>> sc.N, sc.dt, sc.ilc_input, sc.compensation.kind
    (1000, 1e-05, 'setpoint', 'filtered')
    >>> load_preset("tang2019-published").observer is None
    True
    """
    check_choice(name, "preset", PRESET_NAMES)
    return _load(name)


# -- the published preset's failures, measured -----------------------------------------


def norm2(T) -> float:
    """``||T||_2`` of a dense-able operator: ``sqrt(lambda_max(T^T T))`` (symmetric eigensolver).

    Only the largest eigenvalue is computed; it is accurate to rounding relative to
    ``||T||^2``. (A full SVD costs several times more, and much more when OpenBLAS threads
    compete for few cores.)

    Parameters
    ----------
    T : operator or array_like
        A square lifted operator (anything :func:`~liftedilc.operators.to_dense` takes).

    Returns
    -------
    float
        The largest singular value of ``T``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb.presets import norm2
    >>> norm2(np.array([[3.0, 0.0], [0.0, -4.0]]))
    4.0
    """
    Td = to_dense(T)
    n = Td.shape[0]
    lam = sla.eigh(Td.T @ Td, eigvals_only=True, subset_by_index=[n - 1, n - 1])
    return float(np.sqrt(max(lam[0], 0.0)))



@dataclass(frozen=True)
class PublishedAudit:
    """What fails in the published preset, with numbers (made by :func:`audit_published`).

    Parameters
    ----------
    loop_poles_z, loop_poles_s : ndarray
        Poles of the discrete loop with ``P`` as the only feedback (``z``; ``log(z)/dt``).
    loop_error : str
        The :class:`UnstableLoopError` message.
    observer_eigenvalues : ndarray
        ``eig(A~ - L C~)`` for the paper's ``L``.
    observer_error : str
        The :class:`ObserverError` message for the paper's ``L`` (``"Hurwitz"`` if none).
    R_grid : ndarray, shape (m, 2)
        ``[omega, |(1 + Theta1 P)^-1 (1 - Theta1 Q)|(j omega)]`` on a log grid.
    R_sup : float
        Maximum of the grid values (the paper needs ``R < 1``).
    h1 : float
        First Markov parameter of the ZOH plant [m/V].
    q0 : float
        Diagonal of the discretized ``Q``.
    rho_T, norm_T : float
        Spectral radius and 2-norm (:func:`norm2`: the largest eigenvalue of ``T^T T``)
        of the lifted ``T`` on the raw plant.
    sampling_zeros : ndarray
        The sampling zeros of the ZOH plant (voltage input).

    Examples
    --------
    >>> from liftedilc.apps.amb.presets import PublishedAudit, audit_published, build_scenario
    >>> a = audit_published(build_scenario("tang2019-published", N=50))
    >>> isinstance(a, PublishedAudit), a.loop_error.startswith("inner loop is unstable")
    (True, True)
    """

    loop_poles_z: np.ndarray
    loop_poles_s: np.ndarray
    loop_error: str
    observer_eigenvalues: np.ndarray
    observer_error: str
    R_grid: np.ndarray
    R_sup: float
    h1: float
    q0: float
    rho_T: float
    norm_T: float
    sampling_zeros: np.ndarray


def audit_published(scenario: Scenario | None = None) -> PublishedAudit:
    """Measure the failures of the published preset (see :class:`PublishedAudit`).

    Parameters
    ----------
    scenario : Scenario, optional
        The published preset, possibly rebuilt (default :func:`load_preset`
        ``("tang2019-published")``).

    Returns
    -------
    PublishedAudit
        The unstable loop, the rejected observer gain, the paper's ``R`` on a grid and the
        lifted ``T``'s spectral radius and norm.

    Examples
    --------
    With ``P`` as the only feedback the loop has a pole outside the unit circle, and the
    paper's ``R`` condition is not met:

    >>> from liftedilc.apps.amb.presets import audit_published, build_scenario
    >>> a = audit_published(build_scenario("tang2019-published", N=50))
    >>> bool(abs(a.loop_poles_z).max() > 1), bool(a.R_sup >= 1)
    (True, True)
    """
    sc = scenario if scenario is not None else load_preset("tang2019-published")
    plant = sc.plant()
    loop = inner_loop(plant, sc.law.P, dt=sc.dt, check=False)
    try:
        inner_loop(plant, sc.law.P, dt=sc.dt)
        loop_error = "stable"
    except UnstableLoopError as exc:
        loop_error = str(exc)
    zp = loop.poles
    aug = augmented_plant(plant)
    L = np.asarray(PAPER_L if sc.observer_gain is None else sc.observer_gain, float)
    eig = np.linalg.eigvals(aug.A - L[:, None] @ aug.C)
    eig = eig[np.lexsort((eig.imag, -eig.real))]
    try:
        validate_gain(aug.A, aug.C, L)
        obs_err = "Hurwitz"
    except ObserverError as exc:
        obs_err = str(exc)
    # Theta1 is the voltage-to-displacement channel of the scenario's own plant.
    A, Bu, C = (np.asarray(plant.A), np.asarray(plant.B)[:, :1], np.asarray(plant.C))
    eye = np.eye(A.shape[0])
    w = np.logspace(-1, 8, 91)
    th1 = np.array([(C @ np.linalg.solve(1j * wi * eye - A, Bu)).item() for wi in w])
    Pw = PAPER_P[0] + PAPER_P[1] / (1j * w)
    Qw = PAPER_Q[0] + PAPER_Q[1] / (1j * w)
    Rw = np.abs((1 - th1 * Qw) / (1 + th1 * Pw))
    tm = sc.trial_map("classical", check=False)
    T = tm.T
    q_taps, q_lead = as_operator(sc.law.Q).toeplitz_taps()
    return PublishedAudit(
        loop_poles_z=zp, loop_poles_s=np.log(zp.astype(complex)) / sc.dt,
        loop_error=loop_error, observer_eigenvalues=eig, observer_error=obs_err,
        R_grid=np.column_stack([w, Rw]), R_sup=float(Rw.max()), h1=float(tm.maps.G.t0),
        q0=float(q_taps[q_lead]), rho_T=float(T.spectral_radius()),
        norm_T=norm2(T),
        sampling_zeros=sampling_zeros(plant, dt=sc.dt, input_indices=0))


# -- reproduce ------------------------------------------------------------------------


@dataclass(frozen=True)
class PhysicalResults:
    """Measured results of the physical preset (made by :func:`physical_results`).

    Parameters
    ----------
    histories, disturbance_part, time_domain_rel_diff : dict
        See below.
    norm_T : float or None
        See below.
    nonlinear, peak_voltage : dict
        See below.

    Notes
    -----
    ``histories[(reference, scheme)]`` are the lifted trial histories with the paper's
    disturbance; ``disturbance_part[scheme]`` the error of trial ``trials`` driven by the
    disturbance alone (``r = 0``); ``time_domain_rel_diff[(reference, scheme)]`` the
    largest difference between the lifted and the sample-by-sample run relative to the
    largest error (empty without ``time_domain``); ``norm_T`` is ``||T||_2`` (with
    ``norm=True``, a dense O(N^3) eigenvalue problem; else ``None``);
    ``nonlinear[(reference, amplitude)]`` is ``(message, peak voltage)`` of trial 0: the
    message compares the nonlinear force law's run with the linear one (or names the
    sample where the rotor touches the magnet), the peak voltage is that of the *linear*
    run (empty without ``nonlinear``); ``peak_voltage[(reference, scheme)]`` the largest
    applied voltage over all trials of the time-domain run (empty without
    ``time_domain``).

    Examples
    --------
    >>> from liftedilc.apps.amb.presets import build_scenario, physical_results
    >>> r = physical_results(build_scenario("tang2019-physical", N=50), time_domain=False,
    ...                      nonlinear=False)
    >>> r.time_domain_rel_diff, r.nonlinear, r.peak_voltage, r.norm_T
    ({}, {}, {}, None)
    """

    histories: dict
    disturbance_part: dict
    time_domain_rel_diff: dict
    norm_T: float | None
    nonlinear: dict
    peak_voltage: dict


def physical_results(scenario: Scenario | None = None, *, time_domain: bool = True,
                     nonlinear: bool = True, norm: bool = False) -> PhysicalResults:
    """Run the physical preset: both references, both schemes, lifted (and time domain).

    Parameters
    ----------
    scenario : Scenario, optional
        The physical preset, possibly rebuilt (default :func:`load_preset`
        ``("tang2019-physical")``).
    time_domain : bool, optional
        Also run every case sample by sample and compare (default True).
    nonlinear : bool, optional
        Run trial 0 of the classical scheme with the nonlinear force law at
        :data:`NONLINEAR_AMPLITUDES` (default True).
    norm : bool, optional
        Compute ``||T||_2`` of the classical trial map (dense, O(N^3); default False).

    Returns
    -------
    PhysicalResults
        The histories and the measured comparisons.

    Examples
    --------
    >>> from liftedilc.apps.amb.presets import build_scenario, physical_results
    >>> sc = build_scenario("tang2019-physical", N=50)
    >>> r = physical_results(sc, time_domain=False, nonlinear=False)
    >>> sorted(r.histories)[0], len(r.histories[("step", "classical")].errors) == sc.trials + 1
    (('harmonic', 'classical'), True)
    """
    sc = scenario if scenario is not None else load_preset("tang2019-physical")
    hist, diff, dpart, nonlin, vpeak = {}, {}, {}, {}, {}
    for ref in ("step", "harmonic"):
        for kind in SCHEMES:
            h = sc.simulate(kind, ref)
            hist[(ref, kind)] = h
            if time_domain:
                ht = sc.simulate(kind, ref, method="time")
                diff[(ref, kind)] = float(np.abs(ht.errors - h.errors).max()
                                          / np.abs(h.errors).max())
                vpeak[(ref, kind)] = float(np.abs(ht.voltage).max())
    zero = np.zeros(sc.N + 1)
    for kind in SCHEMES:
        dpart[kind] = simulate_lifted(_cached_map(sc, kind), zero, sc.disturbance,
                                      sc.trials).errors[-1]
    if nonlinear:
        scheme = sc.scheme("classical")
        for ref in ("step", "harmonic"):
            for amp in NONLINEAR_AMPLITUDES:
                r = sc.reference(ref) * (amp / 0.5e-3)
                lin = simulate_time_domain(scheme, r, None, 0)
                try:
                    nl = simulate_time_domain(scheme, r, None, 0,
                                              plant_model=AMBNonlinearPlant(sc.params, dt=sc.dt))
                    msg = (f"max|e_nl - e_lin| / max|e_lin| = "
                           f"{np.abs(nl.errors - lin.errors).max() / np.abs(lin.errors).max():.2g}")
                except PhysicalLimitError as exc:
                    msg = str(exc).split(": ", 1)[0] + ": the rotor touches the magnet"
                nonlin[(ref, amp)] = (msg, float(np.abs(lin.voltage).max()))
    norm_T = norm2(_cached_map(sc, "classical").T) if norm else None
    return PhysicalResults(hist, dpart, diff, norm_T, nonlin, vpeak)


def _fmt_c(v: complex) -> str:
    if abs(v.imag) <= 1e-9 * max(1.0, abs(v)):
        return f"{v.real:.4g}"
    return f"{v.real:.4g}{v.imag:+.4g}j"


def _preamble_lines(pub: Scenario, a: PublishedAudit) -> list[str]:
    p = pub.params
    return [
        "liftedilc reproduce: Tang, Yu, Li, Ding (2019), FITEE 20(1):131-140",
        f"AMB default preset (AMrotor): m = {p.mass} kg, x0 = {p.x0 * 1e3:g} mm, "
        f"i0 = {p.i0} A, R = {p.R} ohm (assumed), Ls = {p.Ls:.4g} H, ki = {p.ki:.4g} N/A",
        f"Ts = {pub.dt:g} s, N = {pub.N} samples (t in [0, {pub.N * pub.dt:g}] s), "
        f"h1 = {a.h1:.3e} m/V, sampling zeros "
        + ", ".join(f"{z.real:.3f}" for z in a.sampling_zeros)
        + " (never invert G)",
        ""]


def _published_lines(pub: Scenario, phy: Scenario, a: PublishedAudit) -> list[str]:
    """Items 1-5 of the audit: what fails in the published preset, with its numbers."""
    p = pub.params
    phy_dc = float(phy.feedback.q[-1] / phy.feedback.p[-1])
    out = []
    w = out.append
    w("== tang2019-published: the paper's numbers as printed. What fails, and why ==")
    unstable = [z for z in a.loop_poles_z if abs(z) >= 1]
    w("1. Non-stabilizing P: with P(s) = 1.5 + 2.5/s (Tustin) as the only feedback the loop "
      "has poles")
    w("   z = " + ", ".join(f"{abs(z):.8f}" for z in unstable) + " (|z| >= 1), s = "
      + ", ".join(_fmt_c(np.log(complex(z)) / pub.dt) for z in unstable) + " 1/s: the bearing "
      "falls.")
    w(f"   A static feedback needs (at DC) a gain above kx R / ki = {p.kx * p.R / p.ki:.4g} V/m to "
      f"beat the negative stiffness; P has {PAPER_P[0]:g} V/m (the working design: "
      f"K(0) = {phy_dc:.3g} V/m).")
    w(f"2. Non-Hurwitz L: L = {list(PAPER_L)} gives eig(A~ - L C~) = "
      + ", ".join(_fmt_c(v) for v in a.observer_eigenvalues) + ";")
    w("   one eigenvalue is unstable and one sits at the origin: the ESO diverges.")
    Rg = a.R_grid
    pick = [0, int(np.argmax(Rg[:, 1])), len(Rg) // 2, len(Rg) - 1]
    w("3. R < 1 is unattainable: |(1 + Theta1 P)^-1 (1 - Theta1 Q)|(jw) = "
      + ", ".join(f"{Rg[i, 1]:.6f} at w = {Rg[i, 0]:.3g}" for i in sorted(set(pick))) + ";")
    i3 = int(np.argmin(np.abs(Rg[:, 0] - 1e3)))
    i5 = int(np.argmin(np.abs(Rg[:, 0] - 1e5)))
    w(f"   sup over w in [{Rg[0, 0]:g}, {Rg[-1, 0]:g}] rad/s = {a.R_sup:.6f} >= 1, and "
      f"|T(jw)| -> 1 as w -> infinity (|T| - 1 = {Rg[i3, 1] - 1:.1e} at {Rg[i3, 0]:.0e}, "
      f"{Rg[i5, 1] - 1:.1e} at {Rg[i5, 0]:.0e} rad/s)")
    w("   for every strictly proper Theta1 and proper P, Q: the paper's condition cannot hold.")
    w(f"4. Lifted on the raw plant: rho(T) = 1 - {1 - a.rho_T:.3e} (t0 = (1 - h1 q0), "
      f"h1 q0 = {a.h1 * a.q0:.3e}), ||T||_2 = {a.norm_T:.6f} (dense SVD, N = {pub.N}):")
    w("   nothing is learned (rho ~ 1) and the error is not even monotonically bounded "
      "(||T||_2 > 1).")
    w("5. Compensation T = Theta1^-1 Theta2 (Eq. 33) = (Ls s + R)/ki is improper and has the "
      "wrong sign")
    w("   (exact rejection needs -(Ls s + R)/ki); lifted as -G^-1 G_d it explodes (the "
      "sampling zero near -3.73).")
    w("")
    return out


def _physical_design_lines(phy: Scenario) -> list[str]:
    """The working design: inner loop, ESO, compensation, learning filter, trial map."""
    fb = phy.feedback
    eso = phy.observer
    return [
        "== tang2019-physical: a working design ==",
        "inner loop K(s) = (q2 s^2 + q1 s + q0)/(s^2 + p1 s + p0), all 5 poles at -2000 1/s: "
        f"q = [{', '.join(f'{v:.5g}' for v in fb.q)}], p = [{', '.join(f'{v:.5g}' for v in fb.p)}]",
        "  discrete loop (ZOH plant, Tustin K) poles s = "
        + ", ".join(_fmt_c(v) for v in fb.discrete_poles_s)
        + " 1/s (a 5-fold pole is that sensitive)",
        f"ESO (predictor form, filtered estimate): L_d = [{', '.join(f'{v:.5g}' for v in eso.L)}], "
        "poles exp(-Ts {R/Ls, 4000, 5000, 6000})",
        f"compensation: T_f(s) = -(R + Ls s/(tau s + 1))/ki, tau = {phy.compensation.tau:g} s; "
        f"ILC: Q_L = (Gc^T Gc + {PHYSICAL_BETA:g} I)^-1 Gc^T on the setpoint, P = 0",
        "trial map (both schemes share it, up to rounding): "
        "T = I - Gc Q_L = beta (Gc Gc^T + beta I)^-1,",
        "  symmetric with eigenvalues beta/(beta + sigma_i(Gc)^2):",
        "  ||T||_2 = beta/(beta + sigma_min(Gc)^2) <= 1; sigma_min(Gc) ~ 0 (sampling zeros), so "
        "||T||_2 ~ 1: non-expansive by construction (the argument above), not strictly "
        "contractive; the floating-point certificate is 'inconclusive' (||T||_2 = 1 to rounding)",
        "disturbance: the paper's d_k(t) = 0.01k + 0.001k exp(-2t-1.4k) sin(2t-k) N "
        "(amplitude 1)",
        ""]


def _trial_table_lines(res: PhysicalResults) -> list[str]:
    out = [f"{'reference':<9} {'k':>3}  {'classical ||e||_2':>17} {'max|e|':>10}   "
           f"{'composite ||e||_2':>17} {'max|e|':>10}   [m]"]
    for ref in ("step", "harmonic"):
        hc, hk = res.histories[(ref, "classical")], res.histories[(ref, "composite")]
        for k in REPORT_TRIALS:
            out.append(f"{ref:<9} {k:>3}  {hc.norms()[k]:>17.4e} {hc.max_abs()[k]:>10.3e}   "
                       f"{hk.norms()[k]:>17.4e} {hk.max_abs()[k]:>10.3e}")
    out.append("(step: r(1) = 0.5 mm while y(1) ~ h1 u(0): a relative-degree-3 plant cannot "
               "follow a step at t = 0+, so max|e| stays ~0.5 mm)")
    out.append("")
    return out


def _disturbance_lines(phy: Scenario, res: PhysicalResults) -> list[str]:
    ec, ek = res.disturbance_part["classical"], res.disturbance_part["composite"]
    tail = slice(int(0.9 * phy.N), None)
    out = [f"disturbance-induced error (r = 0) at trial {phy.trials}: classical vs composite"]
    for label, f in (("||e||_2", np.linalg.norm), ("max|e|", lambda e: np.abs(e).max()),
                     ("max|e| last 10% of trial", lambda e: np.abs(e[tail]).max()),
                     ("|e| at t = N Ts", lambda e: abs(e[-1]))):
        vc, vk = f(ec), f(ek)
        out.append(f"  {label:<26} {vc:.3e} m vs {vk:.3e} m: ratio {vc / vk:.3g}")
    out.append("  (the composite scheme removes the steady part; the transient while the ESO "
               "converges")
    out.append("   after the disturbance step at t = 0 of every trial remains and dominates "
               "the 2-norm)")
    return out


def _cross_check_lines(phy: Scenario, res: PhysicalResults, *, time_domain: bool,
                       nonlinear: bool) -> list[str]:
    """The time-domain cross-check and the nonlinear force law, when they were run."""
    out = []
    w = out.append
    if time_domain:
        worst = max(res.time_domain_rel_diff.values())
        w(f"lifted vs sample-by-sample time domain, {phy.trials} trials, both schemes and "
          f"references: max relative difference {worst:.1e}")
        w("peak applied voltage over the trials (linear model, no amplifier limit modelled): "
          + ", ".join(f"{ref} {res.peak_voltage[(ref, 'composite')]:.3g} V"
                      for ref in ("step", "harmonic")))
    if nonlinear:
        w("nonlinear force law (Eq. 3) vs the linear model, trial 0 (inner loop only), "
          "reference scaled to amplitude A:")
        for (ref, amp), (msg, vmax) in res.nonlinear.items():
            w(f"  {ref:<8} A = {amp * 1e6:>5.0f} um ({amp / phy.params.x0:>5.1%} of x0): {msg}"
              f"  [peak voltage {vmax:.3g} V]")
        w("  (the paper's 0.5 mm is 64% of the 0.78 mm air gap: the linearization does not "
          "apply there)")
    return out


def reproduce_report_text(*, time_domain: bool = True, nonlinear: bool = True) -> str:
    """The full text printed by ``liftedilc reproduce`` (a few seconds).

    Parameters
    ----------
    time_domain : bool, optional
        Include the sample-by-sample cross-check (default True; keyword-only).
    nonlinear : bool, optional
        Include the nonlinear force-law runs (default True; keyword-only).

    Returns
    -------
    str
        The audit of the published preset and the results of the physical one.

    Examples
    --------
    >>> from liftedilc.apps.amb import reproduce_report_text
    >>> text = reproduce_report_text(time_domain=False, nonlinear=False)
    >>> "tang2019-published" in text and "tang2019-physical" in text
    True
    """
    t_start = time.perf_counter()
    pub = load_preset("tang2019-published")
    phy = load_preset("tang2019-physical")
    a = audit_published(pub)
    res = physical_results(phy, time_domain=time_domain, nonlinear=nonlinear)
    out = [*_preamble_lines(pub, a), *_published_lines(pub, phy, a),
           *_physical_design_lines(phy), *_trial_table_lines(res),
           *_disturbance_lines(phy, res),
           *_cross_check_lines(phy, res, time_domain=time_domain, nonlinear=nonlinear),
           f"(computed in {time.perf_counter() - t_start:.1f} s)"]
    return "\n".join(out)

__all__ = ["PRESET_NAMES", "SCHEMES", "PAPER_P", "PAPER_Q", "PAPER_L", "REPORT_TRIALS",
           "PHYSICAL_BETA", "Scenario", "load_preset", "PublishedAudit", "audit_published",
           "PhysicalResults", "physical_results", "norm2", "reproduce_report_text"]

