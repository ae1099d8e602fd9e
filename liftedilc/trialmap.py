r"""ILC schemes (composite ESO-ILC and classical ILC) as lifted trial-to-trial maps.

The derivation is in ``docs/theory/composite-eso-ilc.md``; the notation in
``docs/notation.md``. Signals of trial ``k`` (SISO; lifted windows of
``docs/theory/lifting.md``): reference ``r`` sampled at ``0..N``; ``r_in = r(0..N-1)`` is
what the real-time loop sees, ``r_out = r(1..N)`` what the lifted output ``y = y(1..N)`` is
compared with, ``e_k = r_out - y_k``. Inputs (voltage ``v``, disturbance ``d``, setpoint
``rho``, compensation) live at samples ``0..N-1``. ``Z`` is the one-sample delay. The
sampled error seen in real time is ``e_time = Z e + r(0) delta_0`` (``y(0) = 0``: zero
initial state).

**Plant** (ZOH): ``y = G v + G_d d`` (both shift 1). A plant with one input has no
disturbance channel: ``G_d = 0`` and so ``F_d = 0``.

**ESO and compensation** (:mod:`liftedilc.observers`): ``dh = F_u v + F_y y``, ``v = u_c +
T_f dh`` with ``u_c`` the voltage commanded by the loop. Eliminating ``v`` with
``S = (I - T_f F_u)^-1``::

    y = Geff u_c + Gdeff d,   Geff = (I - G S T_f F_y)^-1 G S,  Gdeff = (I - G S T_f F_y)^-1 G_d

``F_u`` and ``F_y`` are strictly causal, so every inverse has unit diagonal and exists for
any N. The observer is exact without disturbance (``F_u + F_y G = 0``), hence ``Geff = G``
and ``Gdeff = (I + G T_f F_y) G_d``: **the composite scheme changes the disturbance map,
not the input map.** Without observer ``Geff = G``, ``Gdeff = G_d`` (classical ILC).

**Inner loop** ``u_c = K(rho - y_time) [+ w]`` (``K`` the lifted controller, shift 0)::

    Den = I + Geff K Z,  H_rho = Den^-1 Geff K,  H_w = Den^-1 Geff,  H_d = Den^-1 Gdeff

The ILC signal enters as setpoint correction (``ilc_input="setpoint"``: ``H = H_rho``, the
physical preset) or as added voltage (``"voltage"``: ``H = H_w``, the paper). The
reference always enters as setpoint: ``y = H u_ilc + H_rho r_in + H_d d`` (without
feedback ``H_rho = 0``).

**ILC law**: any :class:`~liftedilc.laws.base.LearningLaw`. Its trial map on ``H`` is
``T = law.trial_maps(H).error``; a real-time part ``P = law.realtime`` (the current-iteration
law, paper Eq. 17, ``u_k = u_{k-1} + P e_time,k + Q e_{k-1}``) sees ``e_time``, so with
the sensitivity ``(I + H P Z)^-1`` (``I`` without a real-time part)::

    e_k = T e_{k-1} + F_d (d_k - d_{k-1}) + c,
    T   = (I + H P Z)^-1 (I - H Q)  (current-iteration law),
    F_d = -(I + H P Z)^-1 H_d,      c = -(I + H P Z)^-1 H P delta_0 r(0)

and the first trial (``u_{-1} = 0``, ``e_{-1} = 0``) gives
``e_0 = (I + H P Z)^-1 (r_out - H_rho r_in - H P delta_0 r(0) - H_d d_0)``
(``c = 0`` when ``r(0) = 0``). The composite and classical schemes share ``T``; only
``F_d`` differs.

**Several channels** (``docs/theory/mimo.md``): a plant with more than one output (or more
than two inputs) is a ``p x m`` block plant whose inputs are all learning inputs (no
disturbance channel: ``F_d = 0``). Its signals are stacked time-major (``[y(1) all
outputs, y(2) all outputs, ...]``): errors ``e_k`` have ``p N`` entries, the law's inputs
``m N``, the reference ``(N + 1) p`` (or shape ``(N + 1, p)``). ``G`` is the block lifting
(shift 1) and ``T = law.trial_maps(H).error`` for any law with matching blocks. An inner
feedback is an ``m x p`` discrete controller ``u = K (rho - y_time)``: the block form of the
inner-loop formulas above (``Den = I + G K Z``, ``Z`` the delay on the ``p`` channels);
``H = G`` without it (then ``e_0 = r_out``). The single-channel parts of the scheme -- the
law's real-time part, the ESO and compensation -- are refused with
:class:`~liftedilc.errors.SystemTypeError`.

Compensation gain (:func:`compensation_gain`): the paper's Eq. 33 ``T = Theta1^-1 Theta2``
is improper (``Theta1^-1 Theta2 = (Ls s + R)/ki`` for the AMB) and has the wrong sign; the
correct exact gain is ``-(Ls s + R)/ki``, lifted as ``-G^-1 G_d``, which explodes (the
sampling zero near -3.73 of ``G`` becomes a pole): ``"exact"`` warns. ``"filtered"``:
``T_f(s) = -(R + Ls s/(tau s + 1))/ki`` (Tustin); ``"static"``: ``-R/ki``
(``docs/paper-corrections.md``).
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import KW_ONLY, dataclass, replace

import control as ct
import numpy as np

from liftedilc._validate import as_int, as_positive, as_vector, check_choice
from liftedilc.errors import (
    DimensionError,
    InvalidChoiceError,
    InverseGrowthWarning,
    NotSISOError,
    SampleTimeError,
    ScenarioError,
    SingularMarkovError,
    SystemTypeError,
)
from liftedilc.laws import delay_operator
from liftedilc.laws._maps import apply
from liftedilc.laws.base import LearningLaw, input_length, is_learning_law, realtime_filter
from liftedilc.lifting import discretize, lift
from liftedilc.loops import (
    ILC_INPUTS,
    FeedbackDesign,
    check_stable,
    inner_loop,
    is_composite,
    realtime_loop,
)
from liftedilc.observers import ESO
from liftedilc.operators.block import CausalBlockToeplitz
from liftedilc.operators.toeplitz import CausalToeplitz

COMPENSATION_KINDS = ("none", "static", "filtered", "exact", "custom")


@dataclass(frozen=True)
class Compensation:
    """Disturbance compensation ``v = u_c + T_f dh``.

    Built by :func:`compensation_gain`.

    Parameters
    ----------
    kind : str
        One of :data:`COMPENSATION_KINDS`.
    system : control.TransferFunction or None
        Continuous ``T_f(s)`` (``None`` for ``"none"`` and ``"exact"``, which is improper).
    discrete : control.StateSpace or None
        The implemented discrete filter (Tustin); ``None`` for ``"exact"``/``"none"``.
    tau : float or None
        Time constant (s) of the derivative filter of a ``"filtered"`` gain, if known.
    dt : float
        Sample time (s).

    Examples
    --------
    >>> from liftedilc.trialmap import compensation_gain
    >>> Tf = compensation_gain("custom", dt=1e-3, system=-0.5).operator(4)
    >>> Tf.to_dense()
    array([[-0.5,  0. ,  0. ,  0. ],
           [ 0. , -0.5,  0. ,  0. ],
           [ 0. ,  0. , -0.5,  0. ],
           [ 0. ,  0. ,  0. , -0.5]])
    """

    kind: str
    system: ct.TransferFunction | None
    discrete: ct.StateSpace | None
    tau: float | None
    _: KW_ONLY
    dt: float

    def operator(self, N: int, G: CausalToeplitz | None = None,
                 Gd: CausalToeplitz | None = None) -> CausalToeplitz:
        """Lifted ``T_f`` (shift 0). ``"exact"`` needs the lifted ``G`` and ``G_d``."""
        N = as_int(N, "N", minimum=1)
        if self.kind == "none":
            return CausalToeplitz(np.zeros(N))
        if self.kind == "exact":
            if G is None or Gd is None:
                raise SystemTypeError("the exact compensation needs the lifted G and G_d "
                                      "(operator(N, G, Gd))")
            warnings.warn(
                "exact compensation -Theta1^-1 Theta2 is improper (a derivative of the "
                "disturbance estimate); its lifted form -G^-1 G_d inverts G, whose sampling "
                "zero near -3.73 makes the inverse grow like 3.73^n: it explodes",
                InverseGrowthWarning, stacklevel=2)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", InverseGrowthWarning)
                try:
                    Ginv = CausalToeplitz(G.column).inverse()
                except SingularMarkovError as exc:
                    raise SingularMarkovError(
                        f"exact compensation -G^-1 G_d explodes over N={N} samples: {exc}"
                    ) from exc
            return -(Ginv @ CausalToeplitz(Gd.column))
        return lift(self.discrete, N, shift=0).as_causal()


def compensation_gain(kind: str, *, dt: float, system=None,
                      method: str = "tustin") -> Compensation:
    """Compensation gain ``T_f`` of a composite scheme.

    Parameters
    ----------
    kind : str
        ``"none"``; ``"exact"`` (``-G^-1 G_d`` lifted, warns: it explodes on plants with
        sampling zeros); ``"custom"``, ``"static"`` or ``"filtered"`` with ``system`` given
        (a number, or a python-control system; continuous systems are discretized by
        ``method``). The bearing's physical gains are built by
        :func:`liftedilc.apps.amb.amb_compensation_gain`.
    dt : float
        Sample time (s).
    system : float, control.StateSpace or control.TransferFunction, optional
        The filter ``T_f`` (d_hat to voltage); needed unless ``kind`` is ``"none"`` or
        ``"exact"``.
    method : str
        Discretization of a continuous ``system`` (Tustin by default).

    Returns
    -------
    Compensation
        The gain, with its discrete implementation.

    Raises
    ------
    InvalidChoiceError
        If ``kind`` is not one of :data:`COMPENSATION_KINDS`.
    ParameterError
        If ``dt`` is not positive.
    ScenarioError
        If ``system`` is missing for a kind that needs it.
    SystemTypeError
        If ``system`` is neither a number nor a python-control system.

    Examples
    --------
    >>> from liftedilc.trialmap import compensation_gain
    >>> c = compensation_gain("custom", dt=1e-3, system=-0.5)
    >>> float(c.discrete.D[0, 0])
    -0.5
    """
    check_choice(kind, "kind", COMPENSATION_KINDS)
    dt = as_positive(dt, "dt")
    if kind in ("none", "exact"):
        return Compensation(kind, None, None, None, dt=dt)
    if system is None:
        raise ScenarioError(f"kind={kind!r} needs system= (the filter T_f)")
    if isinstance(system, numbers.Real) and not isinstance(system, bool):
        return Compensation(kind, ct.tf([float(system)], [1.0]),
                            ct.ss([], [], [], float(system), dt), None, dt=dt)
    if not isinstance(system, (ct.StateSpace, ct.TransferFunction)):
        raise SystemTypeError(f"system must be a control system, got {type(system).__name__}")
    if ct.isctime(system, strict=True):
        sysd = ct.c2d(ct.ss(system), dt, method)
        tf = system if isinstance(system, ct.TransferFunction) else ct.tf(system)
        return Compensation(kind, tf, sysd, None, dt=dt)
    return Compensation(kind, None, discretize(system, dt=dt, method=method), None, dt=dt)


def _is_multichannel(plant) -> bool:
    """A block plant: several outputs, or more inputs than ``[u, d]``."""
    return plant.noutputs > 1 or plant.ninputs > 2


@dataclass(frozen=True)
class ILCScheme:
    """Everything that defines one ILC scheme on one plant.

    Parameters
    ----------
    plant : control.StateSpace or control.TransferFunction
        Continuous plant with one output ``y`` and inputs ``[u, d]`` (voltage, force) or
        just ``[u]`` (no disturbance channel: ``F_d = 0``); sampled by ZOH. A plant with
        several outputs (or more than two inputs) is a ``p x m`` block plant, all inputs
        learning inputs (module docs: an ``m x p`` feedback; no observer, compensation or
        real-time part).
    dt : float
        Sample time (s).
    N : int
        Trial length (samples).
    law : LearningLaw
        Any learning law (:mod:`liftedilc.laws`) with an ``N``-sample error window and an
        ``N``-sample input window.
    feedback : control.StateSpace or None
        Discrete inner controller acting on ``rho - y`` (``None``: no inner loop). A
        :class:`~liftedilc.loops.FeedbackDesign` or a continuous controller (Tustin at ``dt``)
        is converted on construction.
    observer : ESO or None
        Disturbance observer (one channel only).
    compensation : Compensation or None
        Disturbance compensation fed by the observer (one channel only).
    ilc_input : str
        ``"setpoint"`` (ILC corrects the inner loop's setpoint) or ``"voltage"`` (adds to
        the voltage, the paper's arrangement).
    name : str
        Label used in messages and reports.

    Raises
    ------
    InvalidChoiceError
        If ``ilc_input`` is unknown.
    SystemTypeError
        If ``feedback`` or ``law`` has the wrong type, or a multichannel plant comes with
        an observer, a compensation or a law with a real-time part.
    NotSISOError
        If the plant is not a state-space system with inputs ``[u]`` or ``[u, d]`` and
        one output (and not a block plant either).
    DimensionError
        If the law's windows do not have ``N`` samples, or a block feedback has the wrong
        shape.
    SampleTimeError
        If the observer runs at another ``dt``.

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> scheme.channels, scheme.composite, scheme.has_disturbance_input
    ((1, 1), False, True)
    """

    plant: ct.StateSpace
    _: KW_ONLY
    dt: float
    N: int
    law: LearningLaw
    feedback: ct.StateSpace | None = None
    observer: ESO | None = None
    compensation: Compensation | None = None
    ilc_input: str = "setpoint"
    name: str = ""

    def __post_init__(self):
        check_choice(self.ilc_input, "ilc_input", ILC_INPUTS)
        fb = self.feedback
        if isinstance(fb, FeedbackDesign):
            object.__setattr__(self, "feedback", fb.discrete)
        elif isinstance(fb, (ct.StateSpace, ct.TransferFunction)):
            if ct.isctime(fb, strict=True):  # a continuous controller runs discretized (Tustin)
                object.__setattr__(self, "feedback", ct.c2d(ct.ss(fb), self.dt, "tustin"))
            else:
                object.__setattr__(self, "feedback", discretize(fb, dt=self.dt))
        elif fb is not None:
            raise SystemTypeError("feedback must be a control system, a FeedbackDesign or None, "
                                  f"got {type(fb).__name__}")
        plant = self.plant
        if isinstance(plant, ct.TransferFunction) and (plant.ninputs == 1
                                                       or _is_multichannel(plant)):
            try:
                plant = ct.ss(plant)
            except ct.ControlMIMONotImplemented as exc:       # needs slycot
                raise SystemTypeError(
                    f"the {plant.noutputs} x {plant.ninputs} transfer function cannot be "
                    "converted to state space without slycot: give a control.StateSpace"
                ) from exc
            object.__setattr__(self, "plant", plant)
        if isinstance(plant, ct.StateSpace) and _is_multichannel(plant):
            self._check_multichannel()
        elif not isinstance(plant, ct.StateSpace) or plant.ninputs not in (1, 2) \
                or plant.noutputs != 1:
            raise NotSISOError("plant must be a control.StateSpace with inputs [u, d] or [u] "
                               "and one output")
        if not is_learning_law(self.law):
            raise SystemTypeError("law must be a learning law (N, name, trial_maps, update, "
                                  f"record), got {type(self.law).__name__}")
        if self.law.N != self.N:
            raise DimensionError(f"law is for N={self.law.N}, scheme has N={self.N}")
        if input_length(self.law) != self.N:
            raise DimensionError(
                f"law's input window has {input_length(self.law)} samples, the scheme's "
                f"real-time loop runs N={self.N}: use a law whose input window is the trial "
                "(e.g. an FIR law with window='truncated')")
        if self.observer is not None and not np.isclose(self.observer.dt, self.dt):
            raise SampleTimeError(f"observer dt={self.observer.dt} differs from dt={self.dt}")

    def _check_multichannel(self) -> None:
        """Refuse, by name, the parts of a scheme that exist for one channel only."""
        p, m = self.plant.noutputs, self.plant.ninputs
        fb = self.feedback
        if fb is not None and (fb.noutputs, fb.ninputs) != (m, p):
            raise DimensionError(f"the inner feedback of the {p} x {m} plant must be {m} x {p} "
                                 f"(errors to inputs), got {fb.noutputs} x {fb.ninputs}")
        parts = [("an ESO observer", self.observer),
                 ("a disturbance compensation", self.compensation),
                 ("the law's real-time part (law.realtime)", realtime_filter(self.law))]
        for what, part in parts:
            if part is not None:
                raise SystemTypeError(
                    f"the {p} x {m} plant is multichannel and the scheme has {what}, which "
                    "the trial map models for one channel only")

    @property
    def composite(self) -> bool:
        return is_composite(self.observer, self.compensation)

    @property
    def channels(self) -> tuple[int, int]:
        """``(p, m)``: learning outputs and inputs (``(1, 1)`` for one channel)."""
        if _is_multichannel(self.plant):
            return (int(self.plant.noutputs), int(self.plant.ninputs))
        return (1, 1)

    @property
    def has_disturbance_input(self) -> bool:
        """True when the plant has the disturbance input ``d`` (inputs ``[u, d]``)."""
        return self.plant.ninputs == 2 and not _is_multichannel(self.plant)

    def realtime_loop(self) -> ct.StateSpace:
        """The real-time loop (:func:`liftedilc.loops.realtime_loop`) of this scheme."""
        if _is_multichannel(self.plant):
            raise SystemTypeError(
                f"the real-time loop is assembled for one channel; this plant is "
                f"{self.plant.noutputs} x {self.plant.ninputs} (its loop is the plant itself)")
        return realtime_loop(self.plant, dt=self.dt, feedback=self.feedback,
                             learning_filter=realtime_filter(self.law),
                             observer=self.observer, compensation=self.compensation,
                             ilc_input=self.ilc_input)

    def classical(self) -> ILCScheme:
        """The same scheme without observer and compensation."""
        return replace(self, observer=None, compensation=None,
                       name=(self.name + " (classical)") if self.name else "classical")

    def trial_map(self, *, check: bool = True) -> TrialMap:
        return trial_map(self, check=check)


@dataclass(frozen=True)
class EffectiveMaps:
    """Lifted maps with observer and inner loop closed (all causal Toeplitz).

    ``G_eff``/``Gd_eff``: commanded voltage / disturbance to ``y`` with the observer loop
    closed; ``H``: ILC signal to ``y``; ``H_rho``: setpoint to ``y``; ``H_d``: disturbance
    to ``y`` with everything closed; ``sensitivity``: ``(I + H P Z)^-1``.

    Built by :func:`trial_map` (``TrialMap.maps``); block Toeplitz for a block plant.

    Parameters
    ----------
    G, Gd : CausalToeplitz
        Lifted plant: voltage and disturbance to ``y`` (shift 1).
    G_eff, Gd_eff : CausalToeplitz
        The same with the observer and compensation loop closed.
    H : CausalToeplitz
        ILC signal to ``y`` (``H_rho`` or ``H_w``, by ``ilc_input``).
    H_rho : CausalToeplitz
        Setpoint to ``y`` (zero without inner feedback).
    H_d : CausalToeplitz
        Disturbance to ``y`` with every loop closed.
    sensitivity : CausalToeplitz
        ``(I + H P Z)^-1`` (the identity without a real-time part).
    P : CausalToeplitz or None
        The lifted real-time filter of the law (shift 0), if any.

    Examples
    --------
    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> from liftedilc import trial_map
    >>> m = trial_map(scheme).maps
    >>> m.H is m.G_eff, m.P is None, m.H.shape   # no inner loop, no real-time part
    (True, True, (100, 100))
    """

    G: CausalToeplitz
    Gd: CausalToeplitz
    G_eff: CausalToeplitz
    Gd_eff: CausalToeplitz
    H: CausalToeplitz
    H_rho: CausalToeplitz
    H_d: CausalToeplitz
    sensitivity: CausalToeplitz
    P: CausalToeplitz | None


@dataclass(frozen=True)
class TrialMap:
    """``e_k = T e_{k-1} + F_d (d_k - d_{k-1}) + c(r)`` (see module docs).

    Built by :func:`trial_map`.

    Parameters
    ----------
    T : CausalToeplitz, ndarray or LinearOperator
        The trial-to-trial error map ``law.trial_maps(H).error`` (for the current-iteration
        law: causal Toeplitz when ``Q`` is; dense when ``Q`` is an array; lazy otherwise).
        Accepted by ``certify``.
    F_d : CausalToeplitz
        Forcing operator applied to ``d_k - d_{k-1}``.
    maps : EffectiveMaps
        The lifted closed-loop maps the trial map is made of.
    scheme : ILCScheme
        The scheme it describes.

    Examples
    --------
    Trial 0 and one step of the recursion, without disturbance:

    >>> import control as ct
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> from liftedilc import ILCScheme, current_iteration_law
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> scheme = ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage")
    >>> import numpy as np
    >>> from liftedilc import trial_map
    >>> tm = trial_map(scheme)
    >>> r = np.ones(101)
    >>> e0 = tm.initial_error(r, np.zeros(100))     # no feedback: e_0 = r(1..N)
    >>> bool(np.allclose(e0, r[1:]))
    True
    >>> e1 = tm.step(e0, np.zeros(100), np.zeros(100), r)
    >>> bool(np.allclose(e1, tm.T.to_dense() @ e0))
    True
    """

    T: object
    F_d: CausalToeplitz
    maps: EffectiveMaps
    scheme: ILCScheme

    @property
    def N(self) -> int:
        return self.scheme.N

    @property
    def outputs(self) -> int:
        """Error channels ``p`` (errors have ``p N`` entries, stacked time-major)."""
        return self.scheme.channels[0]

    def reference(self, r) -> np.ndarray:
        """``r`` sampled at ``0..N`` as one vector (``(N + 1) p`` entries, time-major; an
        ``(N + 1, p)`` array is stacked row by row)."""
        p = self.outputs
        if p > 1 and np.ndim(r) == 2 and np.shape(r) == (self.N + 1, p):
            r = np.asarray(r, dtype=float).ravel()
        return as_vector(r, "r", length=(self.N + 1) * p)

    def _r(self, r):
        r, p = self.reference(r), self.outputs
        return r[:-p], r[p:]

    def constant(self, r) -> np.ndarray:
        """The trial-invariant forcing ``c = -(I + H P Z)^-1 H P delta_0 r(0)``."""
        r = self.reference(r)
        m = self.maps
        if m.P is None or r[0] == 0.0:
            return np.zeros(self.N * self.outputs)
        delta = np.zeros(self.N)
        delta[0] = r[0]
        return -m.sensitivity.matvec(m.H.matvec(m.P.matvec(delta)))

    def forcing(self, d_k, d_prev) -> np.ndarray:
        """``F_d (d_k - d_{k-1})`` for disturbances sampled at ``0..N-1``."""
        d_k = as_vector(d_k, "d_k", length=self.N)
        d_prev = as_vector(d_prev, "d_prev", length=self.N)
        return self.F_d.matvec(d_k - d_prev)

    def initial_error(self, r, d0) -> np.ndarray:
        """Error of trial 0 (``u_{-1} = 0``, ``e_{-1} = 0``)."""
        r_in, r_out = self._r(r)
        d0 = as_vector(d0, "d0", length=self.N)
        m = self.maps
        rhs = r_out - m.H_rho.matvec(r_in) - m.H_d.matvec(d0)
        return m.sensitivity.matvec(rhs) + self.constant(r)

    def step(self, e_prev, d_k, d_prev, r=None) -> np.ndarray:
        """One trial: ``T e_{k-1} + F_d (d_k - d_{k-1}) + c``."""
        e_prev = as_vector(e_prev, "e_prev", length=self.N * self.outputs)
        out = _apply(self.T, e_prev) + self.forcing(d_k, d_prev)
        if r is not None:
            out = out + self.constant(r)
        return out


def _apply(op, x) -> np.ndarray:
    return apply(op, x)


def _discrete_ops(scheme: ILCScheme):
    N = scheme.N
    plant_d = discretize(scheme.plant, dt=scheme.dt)
    G = lift(plant_d, N, input_indices=0, shift=1).as_causal()
    if scheme.has_disturbance_input:
        Gd = lift(plant_d, N, input_indices=1, shift=1).as_causal()
    else:
        Gd = CausalToeplitz(np.zeros(N))
    return plant_d, G, Gd


def _closed_loop(scheme: ILCScheme, G: CausalToeplitz, Gd: CausalToeplitz):
    """``G_eff, Gd_eff, H_rho, H_w, H_d`` (module docs)."""
    N = scheme.N
    I = CausalToeplitz.identity(N)
    if scheme.composite:
        Fu, Fy = scheme.observer.lifted(N)
        Tf = scheme.compensation.operator(N, G, Gd)
        S = (I - Tf @ Fu).inverse()
        GS = G @ S
        W = (I - GS @ Tf @ Fy).inverse()
        G_eff = W @ GS
        Gd_eff = W @ Gd
    else:
        G_eff, Gd_eff = G, Gd
    if scheme.feedback is not None:
        K = lift(scheme.feedback, N, shift=0).as_causal()
        Den = (I + G_eff @ K @ delay_operator(N)).inverse()
        H_rho = Den @ G_eff @ K
        H_w = Den @ G_eff
        H_d = Den @ Gd_eff
    else:
        H_rho = CausalToeplitz(np.zeros(N))
        H_w, H_d = G_eff, Gd_eff
    return G_eff, Gd_eff, H_rho, H_w, H_d


def _block_loop_poles(scheme: ILCScheme, plant_d) -> np.ndarray:
    """Poles of the real-time loop of a block plant: the plant, or with ``u = K (rho - y)``."""
    if scheme.feedback is None:
        return np.linalg.eigvals(plant_d.A) if plant_d.nstates else np.array([])
    loop = inner_loop(plant_d, scheme.feedback, dt=scheme.dt, check=False)
    return loop.poles if loop.system.nstates else np.array([])


def _block_trial_map(scheme: ILCScheme, check: bool) -> TrialMap:
    """The trial map of a ``p x m`` block plant, with or without inner loop (module docs)."""
    N, p = scheme.N, scheme.channels[0]
    plant_d = discretize(scheme.plant, dt=scheme.dt)
    if check:
        check_stable(_block_loop_poles(scheme, plant_d), dt=scheme.dt,
                     what=f"real-time loop of scheme {scheme.name or 'unnamed'!r}")
    G = lift(plant_d, N, shift=1).as_block()
    Gd = CausalBlockToeplitz(np.zeros((N, p, 1)))          # no disturbance input
    if scheme.feedback is None:
        H_rho, H_w, H_d = CausalBlockToeplitz(np.zeros((N, p, p))), G, Gd
    else:
        K = lift(scheme.feedback, N, shift=0).as_block()
        Zp = np.zeros((N, p, p))
        if N > 1:
            Zp[1] = np.eye(p)
        Den = (CausalBlockToeplitz.identity(N, p) + G @ K @ CausalBlockToeplitz(Zp)).inverse()
        H_rho, H_w, H_d = Den @ G @ K, Den @ G, Gd
    H = H_rho if scheme.ilc_input == "setpoint" else H_w
    law_maps = scheme.law.trial_maps(H)
    if not law_maps.incremental:
        raise InvalidChoiceError(
            f"law {scheme.law.name!r} is not incremental (u_(k+1) - u_k depends on u_k): its "
            "error recursion has an offset that TrialMap does not model; use its input-space "
            "map law.trial_maps(H).input")
    maps = EffectiveMaps(G=G, Gd=Gd, G_eff=G, Gd_eff=Gd, H=H, H_rho=H_rho, H_d=H_d,
                         sensitivity=CausalBlockToeplitz.identity(N, p), P=None)
    return TrialMap(T=law_maps.error, F_d=-Gd, maps=maps, scheme=scheme)


def trial_map(scheme: ILCScheme, *, check: bool = True) -> TrialMap:
    """The lifted trial map of ``scheme`` (module docs give the derivation).

    With ``check=True`` the real-time loop (plant, inner feedback, the law's real-time
    filter, observer, compensation) must be stable, else
    :class:`~liftedilc.errors.UnstableLoopError` names the poles (checked on the discrete
    state-space interconnection of :func:`liftedilc.loops.realtime_loop`).

    Parameters
    ----------
    scheme : ILCScheme
        Plant, loop, observer, compensation and learning law.
    check : bool
        Check the real-time loop's stability first (default ``True``).

    Returns
    -------
    TrialMap
        ``T`` (``law.trial_maps(H).error``), ``F_d`` and the lifted maps.

    Raises
    ------
    SystemTypeError
        If ``scheme`` is not an :class:`ILCScheme`.
    InvalidChoiceError
        ``ilc_input="setpoint"`` without an inner feedback, or a law that is not
        incremental (its error recursion has an offset this map does not model).
    UnstableLoopError
        If ``check`` and the real-time loop is unstable.

    Examples
    --------
    A P-type law on a stable mass-spring-damper (inputs ``[u, d]``), no inner loop:

    >>> import control as ct
    >>> from liftedilc import ILCScheme, current_iteration_law, trial_map
    >>> msd = ct.ss([[0, 1], [-4, -0.4]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> law = current_iteration_law(None, 50.0, 100, dt=0.01)
    >>> tm = trial_map(ILCScheme(plant=msd, dt=0.01, N=100, law=law, ilc_input="voltage"))
    >>> round(tm.T.t0, 6)          # 1 - 50 h1, h1 = C B (ZOH) ~ dt^2 / 2
    0.997503

    A 2 x 2 plant with a 2 x 2 P-type gain: the map is block causal Toeplitz on stacked
    time-major errors (``2 N`` entries), its leading block ``I - h1 K``:

    >>> import numpy as np
    >>> from liftedilc import p_type
    >>> from liftedilc.laws import ArimotoLaw
    >>> two = ct.ss(-np.eye(2), np.eye(2), [[1.0, 0.2], [0.0, 1.0]], np.zeros((2, 2)))
    >>> law2 = ArimotoLaw(p_type(np.diag([50.0, 20.0]), 100))
    >>> tm2 = trial_map(ILCScheme(plant=two, dt=0.01, N=100, law=law2, ilc_input="voltage"))
    >>> tm2.T.shape, tm2.T.blocks
    ((200, 200), (2, 2))
    """
    if not isinstance(scheme, ILCScheme):
        raise SystemTypeError(f"scheme must be an ILCScheme, got {type(scheme).__name__}")
    N = scheme.N
    if scheme.ilc_input == "setpoint" and scheme.feedback is None:
        raise InvalidChoiceError("ilc_input='setpoint' needs an inner feedback (feedback=None)")
    if scheme.channels != (1, 1):
        return _block_trial_map(scheme, check)
    if check:
        loop = scheme.realtime_loop()
        check_stable(np.linalg.eigvals(loop.A) if loop.nstates else [], dt=scheme.dt,
                     what=f"real-time loop of scheme {scheme.name or 'unnamed'!r}")
    plant_d, G, Gd = _discrete_ops(scheme)
    G_eff, Gd_eff, H_rho, H_w, H_d = _closed_loop(scheme, G, Gd)
    H = H_rho if scheme.ilc_input == "setpoint" else H_w
    Pd = realtime_filter(scheme.law)
    P = None if Pd is None else lift(Pd, N, shift=0).as_causal()
    I = CausalToeplitz.identity(N)
    sens = I if P is None else (I + H @ P @ delay_operator(N)).inverse()
    law_maps = scheme.law.trial_maps(H)
    if not law_maps.incremental:
        raise InvalidChoiceError(
            f"law {scheme.law.name!r} is not incremental (u_(k+1) - u_k depends on u_k): its "
            "error recursion has an offset that TrialMap does not model; use its input-space "
            "map law.trial_maps(H).input")
    F_d = -(sens @ H_d)
    maps = EffectiveMaps(G=G, Gd=Gd, G_eff=G_eff, Gd_eff=Gd_eff, H=H, H_rho=H_rho, H_d=H_d,
                         sensitivity=sens, P=P)
    return TrialMap(T=law_maps.error, F_d=F_d, maps=maps, scheme=scheme)


__all__ = ["COMPENSATION_KINDS", "ILC_INPUTS", "Compensation",
           "compensation_gain", "ILCScheme", "EffectiveMaps", "TrialMap", "trial_map"]
