"""Active magnetic bearing (AMB), one radial degree of freedom, voltage controlled.

Model of Tang, Yu, Li, Ding (2019), FITEE 20(1):131-140, Eqs. (1)-(6), **with the sign
convention corrected** (see ``docs/paper-corrections.md``):

* ``x`` is the rotor displacement, positive towards magnet 1, so the air gaps are
  ``x1 = x0 - x`` (magnet 1) and ``x2 = x0 + x``. With this convention the force of
  Eq. (3) is ``F = K/4 [((i0 + i)/(x0 - x))^2 - ((i0 - i)/(x0 + x))^2]``, and its
  linearization has **negative stiffness** (an unstable plant), as the paper's text says.
  The paper's ``x1 = x0 + x`` with ``k_s = -(K/2) i0^2/x0^3`` gives a stable plant,
  contradicting its own statement that the bearing is open-loop unstable.
* Linear model (state ``[x, v, i]``, inputs ``[u, F_s]``, output ``x``)::

      m dv/dt  = kx x + ki i + F_s,        kx = K i0^2 / x0^3,  ki = K i0 / x0^2
      Ls di/dt = u - R i - ke v,           ke = ki / 2

  (the back-EMF ``ke v`` is the time derivative of the flux linkage; the paper's Eq. (5)
  writes ``k_i dx/dt`` with its own ``k_i = (K/2) i0/x0^2``, which is the same number.)
  Voltage-to-displacement has relative degree 3, force-to-displacement relative degree 2.

Default parameters (:data:`AMB_DEFAULT`): TU Darmstadt AMrotor rig configuration, with
provenance in :attr:`AMBParameters.provenance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import control as ct
import numpy as np

from liftedilc._validate import as_positive
from liftedilc.errors import ParameterError, PhysicalLimitError, SystemTypeError

MU0 = 4e-7 * math.pi  # vacuum permeability [H/m] (pre-2019 exact value; 2019 SI differs by 1e-10)

_DEFAULT_PROVENANCE = {
    "mass": "1.637 kg: half of the 3.274 kg rotor of the TU Darmstadt AMrotor test rig "
            "(one radial bearing carries half the rotor)",
    "turns": "208 turns per pole pair (2 x 104), AMrotor bearing configuration",
    "area": "2.9e-4 m^2 pole face area, AMrotor bearing configuration",
    "pole_angle_deg": "22.5 deg: poles inclined to the force axis; K = mu0 N^2 A cos(22.5 deg)",
    "x0": "0.78 mm nominal air gap, AMrotor configuration",
    "i0": "2.5 A bias current, AMrotor configuration",
    "resistance": "1 ohm: assumed, no published source found",
    "inductance": "derived, ideal magnetic circuit: Ls = K / (2 x0)",
}


@dataclass(frozen=True)
class AMBParameters:
    """Physical parameters of one AMB axis (SI units).

    Parameters
    ----------
    mass : float
        Rotor mass carried by this bearing [kg].
    turns : float
        Coil turns per pole pair ``N``.
    area : float
        Pole face area ``A`` [m^2].
    pole_angle_deg : float
        Inclination of the poles to the force axis [deg]; ``K = mu0 N^2 A cos(angle)``.
    x0 : float
        Nominal air gap [m].
    i0 : float
        Bias current [A].
    resistance : float
        Coil resistance ``R`` [ohm].
    inductance : float or None
        Coil inductance ``Ls`` [H]; ``None`` derives ``K / (2 x0)`` (ideal magnetic circuit).
    provenance : dict
        Where each number comes from.

    Examples
    --------
    >>> from liftedilc.apps.amb import AMB_DEFAULT
    >>> round(AMB_DEFAULT.kx), round(AMB_DEFAULT.ki, 3)
    (191843, 59.855)
    >>> from dataclasses import replace
    >>> replace(AMB_DEFAULT, mass=2.0).mass
    2.0
    """

    mass: float = 1.637
    turns: float = 208.0
    area: float = 2.9e-4
    pole_angle_deg: float = 22.5
    x0: float = 0.78e-3
    i0: float = 2.5
    resistance: float = 1.0
    inductance: float | None = None
    provenance: dict = field(default_factory=lambda: dict(_DEFAULT_PROVENANCE), compare=False,
                             hash=False)

    def __post_init__(self):
        for f in fields(self):
            if f.name in ("provenance", "inductance", "pole_angle_deg"):
                continue
            as_positive(getattr(self, f.name), f.name)
        if self.inductance is not None:
            as_positive(self.inductance, "inductance")
        angle = self.pole_angle_deg
        if isinstance(angle, bool) or not isinstance(angle, (int, float)):
            raise SystemTypeError(f"pole_angle_deg must be a real number, got {angle!r}")
        if not -90 < angle < 90:
            raise ParameterError(f"pole_angle_deg must be in (-90, 90), got {angle!r}")
        if not isinstance(self.provenance, dict):
            raise SystemTypeError(
                f"provenance must be a dict, got {type(self.provenance).__name__}")

    @property
    def K(self) -> float:
        """Magnetic constant ``mu0 N^2 A cos(angle)`` [H m]."""
        return MU0 * self.turns**2 * self.area * math.cos(math.radians(self.pole_angle_deg))

    @property
    def Ls(self) -> float:
        """Coil inductance [H]."""
        return self.inductance if self.inductance is not None else self.K / (2 * self.x0)

    @property
    def R(self) -> float:
        """Coil resistance [ohm] (the ``resistance`` field)."""
        return self.resistance

    @property
    def kx(self) -> float:
        """Negative stiffness coefficient ``K i0^2 / x0^3`` [N/m] (destabilizing)."""
        return self.K * self.i0**2 / self.x0**3

    @property
    def ki(self) -> float:
        """Force-current coefficient ``K i0 / x0^2`` [N/A]."""
        return self.K * self.i0 / self.x0**2

    @property
    def ke(self) -> float:
        """Back-EMF coefficient ``ki / 2`` [V s/m]."""
        return self.ki / 2

    def to_dict(self) -> dict:
        """The numeric fields (no provenance), e.g. for a report or a scenario file."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "provenance"}


#: Default preset: TU Darmstadt AMrotor rig (see :attr:`AMBParameters.provenance`).
AMB_DEFAULT = AMBParameters()


def amb_matrices(params: AMBParameters = AMB_DEFAULT,
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B_u, B_d, C)`` of the linearized AMB, state ``[x, v, i]``.

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`AMB_DEFAULT`).

    Returns
    -------
    A : ndarray, shape (3, 3)
        ``[[0, 1, 0], [kx/m, 0, ki/m], [0, -ke/Ls, -R/Ls]]``.
    B_u : ndarray, shape (3, 1)
        Voltage input ``[0, 0, 1/Ls]`` [per V].
    B_d : ndarray, shape (3, 1)
        Force input ``[0, 1/m, 0]`` [per N].
    C : ndarray, shape (1, 3)
        Displacement output ``[1, 0, 0]``.

    Raises
    ------
    SystemTypeError
        ``params`` is not :class:`AMBParameters`.

    Examples
    --------
    >>> from liftedilc.apps.amb import AMB_DEFAULT as p
    >>> from liftedilc.apps.amb.model import amb_matrices
    >>> A, Bu, Bd, C = amb_matrices()
    >>> bool(A[1, 0] == p.kx / p.mass), bool(Bu[2, 0] == 1 / p.Ls), C.tolist()
    (True, True, [[1.0, 0.0, 0.0]])
    """
    if not isinstance(params, AMBParameters):
        raise SystemTypeError(f"params must be AMBParameters, got {type(params).__name__}")
    m, Ls, R = params.mass, params.Ls, params.R
    A = np.array([[0.0, 1.0, 0.0],
                  [params.kx / m, 0.0, params.ki / m],
                  [0.0, -params.ke / Ls, -R / Ls]])
    Bu = np.array([[0.0], [0.0], [1.0 / Ls]])
    Bd = np.array([[0.0], [1.0 / m], [0.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    return A, Bu, Bd, C


def amb_linear_model(params: AMBParameters = AMB_DEFAULT) -> ct.StateSpace:
    """Linearized AMB as ``control.StateSpace``: inputs ``[u, F_s]``, output ``x``.

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`AMB_DEFAULT`).

    Returns
    -------
    control.StateSpace
        Continuous, state ``[x, v, i]`` [m, m/s, A], inputs voltage ``u`` [V] and force
        ``F_s`` [N], output ``x`` [m]; open-loop unstable (negative stiffness).

    Raises
    ------
    SystemTypeError
        ``params`` is not :class:`AMBParameters`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb import amb_linear_model
    >>> sys = amb_linear_model()
    >>> np.sort(sys.poles().real).round(1)
    array([-154.4, -154.4,  201.6])
    """
    A, Bu, Bd, C = amb_matrices(params)
    return ct.ss(A, np.hstack([Bu, Bd]), C, np.zeros((1, 2)),
                 inputs=["u", "F_s"], outputs=["x"], states=["x", "v", "i"], name="amb")


def magnetic_force(x, i, params: AMBParameters = AMB_DEFAULT) -> float | np.ndarray:
    """Nonlinear bearing force (paper Eq. 3, corrected convention) [N].

    ``F = K/4 [((i0 + i)/(x0 - x))^2 - ((i0 - i)/(x0 + x))^2]`` with ``x`` positive towards
    magnet 1. Valid for ``|x| < x0`` and ``|i| <= i0`` (coil currents non-negative).

    Parameters
    ----------
    x : float or array_like
        Rotor displacement [m].
    i : float or array_like
        Control current [A].
    params : AMBParameters, optional
        The bearing (default :data:`AMB_DEFAULT`).

    Returns
    -------
    float or ndarray
        The force [N], elementwise.

    Raises
    ------
    PhysicalLimitError
        When ``|x| >= x0``: the rotor touches the magnet.

    Examples
    --------
    At the centre the force is exactly ``ki i``; at ``i = 0`` its slope is ``kx``:

    >>> from liftedilc.apps.amb import AMB_DEFAULT as p
    >>> from liftedilc.apps.amb.model import magnetic_force
    >>> round(float(magnetic_force(0.0, 0.1) / (p.ki * 0.1)), 12)
    1.0
    >>> round(float(magnetic_force(1e-9, 0.0) / (p.kx * 1e-9)), 6)
    1.0
    """
    x = np.asarray(x, dtype=float)
    i = np.asarray(i, dtype=float)
    if np.any(np.abs(x) >= params.x0):
        worst = float(np.max(np.abs(x)))
        raise PhysicalLimitError(
            f"displacement |x| = {worst:.4g} m reaches the air gap x0 = {params.x0:.4g} m: "
            "the rotor touches the magnet")
    K, i0, x0 = params.K, params.i0, params.x0
    return K / 4 * (((i0 + i) / (x0 - x)) ** 2 - ((i0 - i) / (x0 + x)) ** 2)


def amb_nonlinear_rhs(state, u: float, force: float,
                      params: AMBParameters = AMB_DEFAULT) -> np.ndarray:
    """Right-hand side of the nonlinear AMB ``d/dt [x, v, i]`` for voltage ``u`` and ``F_s``.

    The electrical equation stays linear (constant ``Ls``); the force law is Eq. (3).

    Parameters
    ----------
    state : array_like, shape (3,)
        ``[x, v, i]`` [m, m/s, A].
    u : float
        Coil voltage [V].
    force : float
        External force ``F_s`` [N].
    params : AMBParameters, optional
        The bearing (default :data:`AMB_DEFAULT`).

    Returns
    -------
    ndarray, shape (3,)
        ``d/dt [x, v, i]``.

    Raises
    ------
    PhysicalLimitError
        When ``|x| >= x0`` (:func:`magnetic_force`).

    Examples
    --------
    At ``x = 0`` the force is linear in the current: the same derivative as the linear
    model's ``A``:

    >>> import numpy as np
    >>> from liftedilc.apps.amb.model import amb_matrices, amb_nonlinear_rhs
    >>> A = amb_matrices()[0]
    >>> bool(np.allclose(amb_nonlinear_rhs([0.0, 0.0, 0.1], 0.0, 0.0), A @ [0.0, 0.0, 0.1]))
    True
    """
    x, v, i = np.asarray(state, dtype=float)
    a = (magnetic_force(x, i, params) + force) / params.mass
    di = (u - params.R * i - params.ke * v) / params.Ls
    return np.array([v, a, di])


def amb_nonlinear_system(params: AMBParameters = AMB_DEFAULT) -> ct.NonlinearIOSystem:
    """The nonlinear AMB as a python-control ``NonlinearIOSystem`` (inputs ``[u, F_s]``).

    Parameters
    ----------
    params : AMBParameters, optional
        The bearing (default :data:`AMB_DEFAULT`).

    Returns
    -------
    control.NonlinearIOSystem
        Continuous, states ``[x, v, i]``, inputs ``[u, F_s]``, output ``x``; its dynamics
        are :func:`amb_nonlinear_rhs`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.amb import AMB_DEFAULT as p
    >>> from liftedilc.apps.amb.model import amb_nonlinear_system
    >>> s = amb_nonlinear_system()
    >>> s.nstates, s.input_labels
    (3, ['u', 'F_s'])
    >>> dx = s.dynamics(0.0, [0.0, 0.0, 0.1], [0.0, 0.0])
    >>> bool(np.isclose(dx[1], p.ki * 0.1 / p.mass))
    True
    """
    def update(t, s, uu, p):
        return amb_nonlinear_rhs(s, uu[0], uu[1], params)

    def output(t, s, uu, p):
        return s[:1]

    return ct.nlsys(update, output, inputs=["u", "F_s"], outputs=["x"],
                    states=["x", "v", "i"], name="amb_nonlinear")
