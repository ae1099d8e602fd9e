"""Result records of the synthesis: designs, checks, solver statistics, certificates.

Every record is a frozen dataclass with a ``to_dict()`` that gives plain JSON types (the
``filter.json`` of ``liftedilc synthesize``, see ``docs/command-line.md``).
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field

import control as ct
import numpy as np

from liftedilc.operators.frequency import fir_frequency_response


def _jsonable(value):
    """Numbers, arrays and nested containers as plain JSON types (complex as [re, im])."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (complex, np.complexfloating)):
        return [float(value.real), float(value.imag)]
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def _summary(check) -> dict | None:
    if check is None:
        return None
    out = {k: getattr(check, k) for k in check.__dataclass_fields__ if k != "omega"}
    if hasattr(check, "omega"):
        out["n_points"] = int(check.omega.size)
    return _jsonable(out)


@dataclass(frozen=True)
class SolverStats:
    """What the solver reported, plus our own timings.

    Parameters
    ----------
    status : str
        cvxpy status of the final solve (``"optimal"`` or ``"optimal_inaccurate"``).
    solver : str
        Solver name as reported by cvxpy.
    iterations : int
        Interior-point iterations, summed over all solves.
    solve_time : float
        Solver time in seconds, summed over all solves.
    setup_time : float or None
        Solver setup time as reported (Clarabel reports none through cvxpy).
    compile_time : float
        cvxpy canonicalization time in seconds, summed.
    wall_time : float
        Wall-clock time of the whole synthesis call (solves, exchange rounds, checks).
    rounds : int
        Number of solves (exchange rounds; 1 for a direct solve).
    statuses : tuple of str
        Status of every solve.
    inaccurate : bool
        Whether the final solve was ``optimal_inaccurate``.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.synthesis import synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16,
    ...                                check_plants=[ct.tf([2.5], [1], dt=1.0)])
    >>> d.solver.status, d.solver.rounds, d.solver.inaccurate
    ('optimal', 1, False)
    """

    status: str
    solver: str
    iterations: int
    solve_time: float
    setup_time: float | None
    compile_time: float
    wall_time: float
    rounds: int
    statuses: tuple[str, ...]
    inaccurate: bool


@dataclass(frozen=True)
class CausalLimit:
    """A zero outside the unit circle that pins every causal filter's sup at ``bound``.

    Parameters
    ----------
    zero : complex
        The zero ``z0`` of the sampled plant, ``|z0| > 1``.
    plant_index : int
        Which plant (of the design set) has it.
    bound : float
        Lower bound on ``sup_w |Q (1 - G L)|`` for every causal FIR ``L`` (1 without
        ``Q``, ``|Q(z0)|`` with a causal stable ``Q``).
    message : str
        The explanation given to the user.

    Examples
    --------
    A triple lag sampled at 0.1 s has the sampling zero near -3.46: no causal filter
    converges monotonically:

    >>> import control as ct
    >>> from liftedilc.synthesis import causal_limit
    >>> lim = causal_limit(ct.tf([1], [1, 3, 3, 1]), dt=0.1)
    >>> round(lim.zero.real, 3), lim.plant_index, lim.bound
    (-3.463, 0, 1.0)
    """

    zero: complex
    plant_index: int
    bound: float
    message: str


@dataclass(frozen=True)
class FrequencyCheck:
    """The objective evaluated on a grid denser than the design grid.

    Parameters
    ----------
    omega : ndarray
        Check frequencies in rad/sample.
    per_plant : ndarray
        ``max_w |Q (1 - G_p L)|`` per plant on the check grid.
    worst : float
        Maximum over plants.
    worst_omega : float
        Frequency of the maximum (rad/sample).
    factor : int
        Density relative to the design grid.
    gain_max : float
        ``max_w |L|`` on the check grid (noise amplification).

    Examples
    --------
    ``L = 1/G`` for ``G = 2``: the objective vanishes and ``|L| = 0.5``:

    >>> import control as ct
    >>> from liftedilc.synthesis import synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16,
    ...                                check_plants=[ct.tf([2.5], [1], dt=1.0)])
    >>> d.offgrid.worst, d.offgrid.gain_max, d.offgrid.factor
    (0.0, 0.5, 16)
    """

    omega: np.ndarray = field(repr=False)
    per_plant: np.ndarray
    worst: float
    worst_omega: float
    factor: int
    gain_max: float


@dataclass(frozen=True)
class PlantSetCheck:
    """The design evaluated on plants it was not designed for.

    Parameters
    ----------
    per_plant : ndarray
        Dense-grid ``max_w |Q (1 - G_p L)|`` for each check plant.
    worst : float
        Maximum over the check plants.
    worst_index : int
        Index of the worst check plant.

    Examples
    --------
    ``L = 0.5`` on a plant of gain 2.5 leaves ``|1 - 2.5 * 0.5| = 0.25``:

    >>> import control as ct
    >>> from liftedilc.synthesis import synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16,
    ...                                check_plants=[ct.tf([2.5], [1], dt=1.0)])
    >>> d.plant_check.worst, d.plant_check.n_plants
    (0.25, 1)
    """

    per_plant: np.ndarray
    worst: float
    worst_index: int

    @property
    def n_plants(self) -> int:
        return int(self.per_plant.shape[0])


@dataclass(frozen=True)
class LearningFilterDesign:
    """Result of :func:`synthesize_learning_filter`.

    Unpacks as ``taps, lead, objective = design``.

    Parameters
    ----------
    taps : ndarray
        ``taps[j] = l_{j - lead}``: lead taps first, then causal taps.
    lead : int
        Number of non-causal taps.
    filter : control.TransferFunction
        The *causal part* ``z^-lead L(z) = sum_j taps[j] z^-j`` with the plant's ``dt``.
        python-control cannot represent a non-causal filter as a proper transfer function;
        the learning filter is ``z^lead`` times this one, and with ``window="pre-actuated"``
        the lead is realized by starting the input ``lead`` samples early.
    objective : float
        The design objective *recomputed from the taps* (worst plant): the design-grid
        maximum of ``|Q (1 - G L)|`` (frequency method) or ``sigma_max`` of the lifted map
        (lifted method).
    per_plant : ndarray
        The recomputed objective per design plant.
    solver_objective : float
        What the solver claimed (for comparison only; never used).
    lower_bound : float
        For the exchange method, the optimum on the active subset: the design-grid optimum
        lies in ``[lower_bound, objective]``. Equal to ``solver_objective`` otherwise.
    method : str
        ``"frequency"`` or ``"lifted"``.
    window : str
        ``"pre-actuated"`` or ``"truncated"``.
    exact_toeplitz : bool
        Whether the lifted trial map is an exact Toeplitz section, so that the frequency
        sup bounds its norm for every N (pre-actuated with no Q, or causal).
    N : int or None
        Trial length of the lifted design.
    omega : ndarray or None
        Design grid (rad/sample) of the frequency method.
    offgrid : FrequencyCheck
        Off-grid check of the objective and the filter gain.
    plant_check : PlantSetCheck or None
        Check on ``check_plants``.
    solver : SolverStats
        Solver statistics.
    causal_limit : CausalLimit or None
        Set when ``lead = 0`` and a plant has a zero outside the unit circle.
    messages : tuple of str
        Warnings and explanations, also issued as Python warnings.
    dt : float
        Sample time.
    gain_bound : float or None
        The imposed ``max_w |L| <= gain_bound`` (on the design grid).
    tap_bounds : tuple or None
        The imposed ``(lower, upper)`` tap bounds.
    systems : tuple of control.StateSpace
        The discrete design plants (before the relative-degree shift).
    shifts : tuple of int
        Their relative-degree shifts.
    Q : object, optional
        The Q-filter the design was made for (``None``: none).

    Examples
    --------
    A static plant of gain 2: the optimal single tap is ``L = 1/2`` at every frequency:

    >>> import control as ct, numpy as np
    >>> from liftedilc.synthesis import synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16)
    >>> taps, lead, objective = d
    >>> round(float(taps[0]), 6), lead, objective < 1e-9, d.causal_taps
    (0.5, 0, True, 1)
    >>> np.round(d.frequency_response([0.0, np.pi]).real, 6).tolist()
    [0.5, 0.5]
    """

    taps: np.ndarray
    lead: int
    filter: ct.TransferFunction = field(repr=False)
    objective: float
    per_plant: np.ndarray
    solver_objective: float
    lower_bound: float
    method: str
    window: str
    exact_toeplitz: bool
    N: int | None
    omega: np.ndarray | None = field(repr=False)
    offgrid: FrequencyCheck
    plant_check: PlantSetCheck | None
    solver: SolverStats
    causal_limit: CausalLimit | None
    messages: tuple[str, ...]
    _: KW_ONLY
    dt: float
    gain_bound: float | None
    tap_bounds: tuple | None
    systems: tuple = field(repr=False)
    shifts: tuple[int, ...] = field(repr=False)
    Q: object = field(default=None, repr=False)

    def __iter__(self):
        return iter((self.taps, self.lead, self.objective))

    @property
    def causal_taps(self) -> int:
        return int(self.taps.shape[0] - self.lead)

    def to_dict(self) -> dict:
        """JSON-ready record: taps, lead, the causal-part transfer function, every check."""
        lim = self.causal_limit
        return _jsonable({
            "kind": "learning_filter", "taps": self.taps, "lead": self.lead,
            "causal_taps": self.causal_taps, "dt": self.dt,
            "transfer_function": {
                "num": self.taps, "den": [1.0] + [0.0] * (self.taps.size - 1), "dt": self.dt,
                "note": "causal part z^-lead L(z); the filter is z^lead times this"},
            "method": self.method, "window": self.window,
            "exact_toeplitz": self.exact_toeplitz, "N": self.N,
            "objective": self.objective, "per_plant": self.per_plant,
            "solver_objective": self.solver_objective, "lower_bound": self.lower_bound,
            "design_grid_points": None if self.omega is None else int(self.omega.size),
            "offgrid": _summary(self.offgrid), "plant_check": _summary(self.plant_check),
            "solver": {k: getattr(self.solver, k) for k in self.solver.__dataclass_fields__},
            "causal_limit": None if lim is None else {
                "zero": lim.zero, "plant_index": lim.plant_index, "bound": lim.bound,
                "message": lim.message},
            "messages": list(self.messages), "gain_bound": self.gain_bound,
            "tap_bounds": None if self.tap_bounds is None else [
                [None if not np.isfinite(v) else float(v) for v in side]
                for side in self.tap_bounds],
            "n_plants": len(self.systems), "shifts": list(self.shifts),
        })

    def frequency_response(self, omega) -> np.ndarray:
        """``L(e^{jw})`` (including the lead) at ``omega`` in rad/sample."""
        return fir_frequency_response(self.taps, self.lead, omega)


@dataclass(frozen=True)
class CompensationDesign:
    """Result of :func:`synthesize_compensation_gain`.

    Unpacks as ``taps, lead, objective = design``.

    Parameters
    ----------
    taps, lead : ndarray, int
        FIR taps of ``T_f`` (same convention as :class:`LearningFilterDesign`: ``lead``
        non-causal taps first, then :attr:`causal_taps` causal ones).
    filter : control.TransferFunction or None
        Causal part ``z^-lead T_f(z)`` (needs ``dt``).
    objective : float
        Recomputed ``max |W (G_d + G T_f F)|`` (frequency) or ``sigma_max`` (lifted), worst
        case over the plant set.
    per_plant : ndarray
        Recomputed objective per plant.
    baseline : float
        The same norm with ``T_f = 0`` (no compensation), for comparison.
    solver_objective, lower_bound : float
        As in :class:`LearningFilterDesign`.
    method : str
        ``"frequency"`` or ``"lifted"``.
    omega : ndarray or None
        Design frequencies.
    offgrid : FrequencyCheck or None
        Off-grid check (only when all maps were given as systems).
    solver : SolverStats
        Solver statistics.

    Examples
    --------
    Cancel ``G_d = -G`` with ``F = 1``: ``T_f = 1`` makes ``G_d + G T_f F`` vanish, and the
    baseline is ``max |G| = 2`` at DC for ``G = 1/(1 - 0.5 e^{-jw})``:

    >>> import numpy as np
    >>> from liftedilc.synthesis import synthesize_compensation_gain
    >>> w = np.linspace(0, np.pi, 64)
    >>> G = 1 / (1 - 0.5 * np.exp(-1j * w))
    >>> d = synthesize_compensation_gain(-G, G, np.ones(64), causal_taps=2, omega=w)
    >>> np.round(d.taps, 6) + 0.0, round(d.baseline, 6), d.objective < 1e-6
    (array([1., 0.]), 2.0, True)
    """

    taps: np.ndarray
    lead: int
    filter: ct.TransferFunction | None = field(repr=False)
    objective: float
    per_plant: np.ndarray
    baseline: float
    solver_objective: float
    lower_bound: float
    method: str
    omega: np.ndarray | None = field(repr=False)
    offgrid: FrequencyCheck | None
    solver: SolverStats

    def __iter__(self):
        return iter((self.taps, self.lead, self.objective))

    @property
    def causal_taps(self) -> int:
        return int(self.taps.shape[0] - self.lead)

    def frequency_response(self, omega) -> np.ndarray:
        """``T_f(e^{jw})`` (including the lead) at ``omega`` in rad/sample."""
        return fir_frequency_response(self.taps, self.lead, omega)

    def to_dict(self) -> dict:
        """JSON-ready record of the compensation design."""
        return _jsonable({
            "kind": "compensation_gain", "taps": self.taps, "lead": self.lead,
            "objective": self.objective, "per_plant": self.per_plant,
            "baseline": self.baseline, "solver_objective": self.solver_objective,
            "lower_bound": self.lower_bound, "method": self.method,
            "offgrid": _summary(self.offgrid),
            "solver": {k: getattr(self.solver, k) for k in self.solver.__dataclass_fields__},
        })


@dataclass(frozen=True)
class DesignCertificate:
    """Certificate of a synthesized learning filter at trial length N (all plants).

    Parameters
    ----------
    verdict : str
        Worst verdict over the plants (order: divergent, not monotonic, asymptotic only,
        inconclusive, monotonic).
    upper : float
        Largest proven upper bound on ``||T_p||_2`` over plants.
    lower : float
        Largest proven lower bound.
    per_plant : tuple
        One :class:`~liftedilc.certification.Certificate` per plant (JSON-serializable,
        re-checkable with :func:`~liftedilc.certification.verify_certificate`).
    N : int
        Trial length.
    window : str
        Trial window of the certified map.
    exact_toeplitz : bool
        ``False`` flags a truncated (same-window) non-causal filter.
    inaccurate_solution : bool
        The synthesis solver reported ``optimal_inaccurate``.
    offgrid : FrequencyCheck
        The design's off-grid check.
    plant_check : PlantSetCheck or None
        The design's check on a denser plant set.

    Examples
    --------
    ``L = 1/G`` on a static plant of gain 2: the trial map is 0 at ``N = 3``:

    >>> import control as ct
    >>> from liftedilc.synthesis import certify_design, synthesize_learning_filter
    >>> d = synthesize_learning_filter(ct.tf([2.0], [1], dt=1.0), causal_taps=1, grid=16)
    >>> c = certify_design(d, 3)
    >>> c.verdict, c.upper < 1e-9, c.N, len(c.per_plant)
    ('monotonic', True, 3, 1)
    """

    verdict: str
    upper: float
    lower: float
    per_plant: tuple
    N: int
    window: str
    exact_toeplitz: bool
    inaccurate_solution: bool
    offgrid: FrequencyCheck
    plant_check: PlantSetCheck | None

    def to_dict(self) -> dict:
        """JSON-ready record; each plant's full certificate via its own ``to_dict()``."""
        return _jsonable({
            "verdict": self.verdict, "upper": self.upper, "lower": self.lower, "N": self.N,
            "window": self.window, "exact_toeplitz": self.exact_toeplitz,
            "inaccurate_solution": self.inaccurate_solution,
            "offgrid": _summary(self.offgrid), "plant_check": _summary(self.plant_check),
            "per_plant": [c.to_dict() for c in self.per_plant],
        })



__all__ = ["SolverStats", "CausalLimit", "FrequencyCheck", "PlantSetCheck",
           "LearningFilterDesign", "CompensationDesign", "DesignCertificate"]
