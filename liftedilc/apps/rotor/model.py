"""A rigid rotor on two radial magnetic bearings A and B: 4 coupled axes, gyroscopics.

Coordinates (``docs/rotor.md``): the rotor axis is ``z``, the centre of mass at ``z = 0``,
bearing A at ``z = +a``, bearing B at ``z = -b``. The centre moves by ``(x, y)``, the axis
tilts with slopes ``phi = dx/dz`` and ``psi = dy/dz``, so the bearing displacements are

    x_A = x + a phi,   x_B = x - b phi,   y_A = y + a psi,   y_B = y - b psi.

The rotor spins at ``Omega`` (rad/s) about ``+z`` (from ``x`` towards ``y``). Newton-Euler
for small tilts (angular momentum ``J_t`` times the tilt rates plus ``J_p Omega`` along the
tilted axis; Genta 2005, *Dynamics of Rotating Systems*, Springer, the rigid-rotor chapters;
Schweitzer & Maslen 2009, *Magnetic Bearings*, Springer, the rigid-rotor dynamics) gives

    m x''                      = F_xA + F_xB
    J_t phi'' + Omega J_p psi' = a F_xA - b F_xB
    m y''                      = F_yA + F_yB
    J_t psi'' - Omega J_p phi' = a F_yA - b F_yB

(the skew-symmetric gyroscopic term couples the two tilt axes; a free spinning rotor
nutates forward at ``Omega J_p / J_t``). Each of the four bearing axes is the electromagnet
of :mod:`liftedilc.apps.amb.model`, linearized like the single bearing (Tang et al. 2019,
corrected sign): ``F = kx q + ki i`` with ``q`` the displacement at that bearing and

    Ls di/dt = u - R i - ke q'.

Bearing-coordinate equations: with ``T = [[1, a], [1, -b]]`` mapping ``(x, phi)`` to
``(x_A, x_B)``, ``M_b q_b'' + G_b q_b' = kx q_b + ki i`` with ``M_b = T^-T diag(m, J_t)
T^-1`` and ``G_b = T^-T [[0, 0], [0, +-Omega J_p]] T^-1`` between the planes.

Channel order everywhere: ``[x_A, y_A, x_B, y_B]`` (inputs: the four coil voltages in the
same order; outputs: the four bearing displacements). State: the four displacements, the
four velocities, the four currents (12 states).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import control as ct
import numpy as np

from liftedilc._validate import as_positive
from liftedilc.apps.amb.model import AMB_DEFAULT, AMBParameters
from liftedilc.errors import ParameterError, SystemTypeError

#: The four bearing axes, in the order of inputs, outputs and state blocks.
AXES = ("x_A", "y_A", "x_B", "y_B")

#: Density of steel [kg/m^3] used by the assumed geometry (structural steel, 7850).
STEEL_DENSITY = 7850.0

# Assumed geometry (no published rotor geometry of the AMrotor rig was found): a steel
# shaft of 20 mm diameter and 400 mm length carrying one central steel disc of 120 mm
# diameter; the disc's thickness makes the total the rig's 3.274 kg.
_SHAFT_D, _SHAFT_L, _DISC_D = 0.020, 0.400, 0.120
_MASS = 3.274


def _assumed_inertia() -> tuple[float, float, float]:
    """``(J_t, J_p, disc thickness)`` of the assumed shaft + central disc (about the CoM)."""
    rs, rd = _SHAFT_D / 2, _DISC_D / 2
    m_shaft = STEEL_DENSITY * math.pi * rs**2 * _SHAFT_L
    m_disc = _MASS - m_shaft
    t = m_disc / (STEEL_DENSITY * math.pi * rd**2)
    jp = m_shaft * rs**2 / 2 + m_disc * rd**2 / 2
    jt = m_shaft * (3 * rs**2 + _SHAFT_L**2) / 12 + m_disc * (3 * rd**2 + t**2) / 12
    return jt, jp, t


_JT, _JP, _DISC_T = _assumed_inertia()

_DEFAULT_PROVENANCE = {
    "mass": "3.274 kg: the rotor of the TU Darmstadt AMrotor test rig (the single-bearing "
            "preset AMB_DEFAULT carries half of it)",
    "Jt": f"{_JT:.5g} kg m^2: assumed geometry (no published rotor geometry found): steel "
          f"shaft 20 mm x 400 mm plus a central steel disc 120 mm x {_DISC_T * 1e3:.1f} mm "
          "(thickness from the 3.274 kg total), J_t = sum m (3 r^2 + l^2) / 12",
    "Jp": f"{_JP:.5g} kg m^2: same assumed geometry, J_p = sum m r^2 / 2 (J_p/J_t = "
          f"{_JP / _JT:.3f}: a disc rotor, gyroscopically significant, unlike a bare shaft)",
    "a": "0.10 m: assumed, bearings 100 mm inboard of the shaft ends (the overhangs carry "
         "sensor targets and the motor; symmetric rotor). Bearings at +-0.15 m make the "
         "tilt mode so light (J_t / (m a b) = 0.21) that the four identical single-bearing "
         "loops no longer stabilize it",
    "b": "0.10 m: assumed, as a",
    "bearing": "each bearing axis is the single-axis electromagnet AMB_DEFAULT (its ki, kx, "
               "R, Ls, ke; its mass field is not used: the rotor's inertia replaces it)",
}


@dataclass(frozen=True)
class RotorParameters:
    """A rigid rotor on two radial bearings (SI units).

    Parameters
    ----------
    mass : float
        Rotor mass ``m`` [kg].
    Jt : float
        Transverse moment of inertia about the centre of mass [kg m^2].
    Jp : float
        Polar moment of inertia [kg m^2] (any non-negative value; 0 removes gyroscopics).
    a, b : float
        Distances of bearings A (at ``z = +a``) and B (at ``z = -b``) from the centre of
        mass [m].
    bearing : AMBParameters
        The electromagnet of every bearing axis (its ``ki``, ``kx``, ``R``, ``Ls``, ``ke``).
    provenance : dict
        Where each number comes from.

    Raises
    ------
    ParameterError
        ``mass``, ``Jt``, ``a`` or ``b`` not positive, or ``Jp`` negative or not finite.
    NonFiniteError
        ``mass``, ``Jt``, ``a`` or ``b`` infinite or NaN.
    SystemTypeError
        A non-numeric field, ``bearing`` not :class:`~liftedilc.apps.amb.model.AMBParameters`,
        or ``provenance`` not a dict.

    Examples
    --------
    >>> from liftedilc.apps.rotor import ROTOR_DEFAULT
    >>> ROTOR_DEFAULT.mass, round(ROTOR_DEFAULT.Jt, 6), round(ROTOR_DEFAULT.Jp, 6)
    (3.274, 0.015363, 0.004167)
    """

    mass: float = _MASS
    Jt: float = _JT
    Jp: float = _JP
    a: float = 0.10
    b: float = 0.10
    bearing: AMBParameters = AMB_DEFAULT
    provenance: dict = field(default_factory=lambda: dict(_DEFAULT_PROVENANCE), compare=False,
                             hash=False)

    def __post_init__(self):
        for name in ("mass", "Jt", "a", "b"):
            as_positive(getattr(self, name), name)
        jp = self.Jp
        if isinstance(jp, bool) or not isinstance(jp, (int, float)) or not math.isfinite(jp) \
                or jp < 0:
            raise ParameterError(f"Jp must be a finite non-negative number, got {jp!r}")
        if not isinstance(self.bearing, AMBParameters):
            raise SystemTypeError(
                f"bearing must be AMBParameters, got {type(self.bearing).__name__}")
        if not isinstance(self.provenance, dict):
            raise SystemTypeError(
                f"provenance must be a dict, got {type(self.provenance).__name__}")

    @property
    def transform(self) -> np.ndarray:
        """``T``: ``(x, phi) -> (x_A, x_B)`` (the same for ``(y, psi) -> (y_A, y_B)``)."""
        return np.array([[1.0, self.a], [1.0, -self.b]])

    def to_dict(self) -> dict:
        """The numeric fields (the bearing as its own dict), e.g. for a report."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("provenance", "bearing")}
        out["bearing"] = self.bearing.to_dict()
        return out


#: Default preset: the AMrotor rig's mass and bearings, assumed geometry (see provenance).
ROTOR_DEFAULT = RotorParameters()


def _check(params) -> RotorParameters:
    if not isinstance(params, RotorParameters):
        raise SystemTypeError(f"params must be RotorParameters, got {type(params).__name__}")
    return params


def _speed(speed) -> float:
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) \
            or not math.isfinite(speed):
        raise ParameterError(f"speed must be a finite number of rad/s, got {speed!r}")
    return float(speed)


def rotor_mechanics(params: RotorParameters = ROTOR_DEFAULT, speed: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(M_b, G_b)``: mass and gyroscopic matrices in bearing coordinates ``AXES``.

    ``M_b q'' + G_b q' = f`` with ``q = [x_A, y_A, x_B, y_B]`` and ``f`` the four bearing
    forces; ``M_b`` symmetric positive definite, ``G_b`` skew-symmetric (zero at
    standstill).

    Parameters
    ----------
    params : RotorParameters
        The rotor and its bearings (default :data:`ROTOR_DEFAULT`).
    speed : float
        Spin speed ``Omega`` [rad/s] (the gyroscopic coupling ``Omega J_p``).

    Returns
    -------
    M_b : numpy.ndarray, shape (4, 4)
        Mass matrix [kg] in bearing coordinates.
    G_b : numpy.ndarray, shape (4, 4)
        Gyroscopic matrix [kg/s].

    Raises
    ------
    SystemTypeError
        ``params`` is not :class:`RotorParameters`.
    ParameterError
        ``speed`` is not a finite number.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import rotor_mechanics
    >>> M, G = rotor_mechanics(speed=1000.0)
    >>> bool(np.allclose(M, M.T)), bool(np.allclose(G, -G.T))
    (True, True)
    """
    p = _check(params)
    omega = _speed(speed)
    Ti = np.linalg.inv(p.transform)
    m_plane = Ti.T @ np.diag([p.mass, p.Jt]) @ Ti          # (x_A, x_B) plane
    g_tilt = Ti.T @ np.diag([0.0, omega * p.Jp]) @ Ti      # psi' into the phi equation
    # Centre coordinates ordered (x, phi, y, psi) -> bearing order (x_A, y_A, x_B, y_B).
    M = np.zeros((4, 4))
    G = np.zeros((4, 4))
    ix, iy = [0, 2], [1, 3]
    M[np.ix_(ix, ix)] = m_plane
    M[np.ix_(iy, iy)] = m_plane
    # J_t phi'' + Omega J_p psi' (x plane), J_t psi'' - Omega J_p phi' (y plane).
    G[np.ix_(ix, iy)] = g_tilt
    G[np.ix_(iy, ix)] = -g_tilt
    return M, G


def rotor_force_model(params: RotorParameters = ROTOR_DEFAULT, speed: float = 0.0
                      ) -> ct.StateSpace:
    """The rotor on the bearings' negative stiffness, driven by the four coil currents.

    State ``[q, q']`` (8), inputs the currents ``i`` (``F = kx q + ki i``), outputs ``q``;
    the current-controlled bearing (no coil dynamics). Its poles at standstill are
    ``+-sqrt(2 kx / m)`` (translation) and ``+-sqrt(2 a^2 kx / J_t)`` (tilt) for
    ``a = b``.

    Parameters
    ----------
    params : RotorParameters
        The rotor and its bearings (default :data:`ROTOR_DEFAULT`).
    speed : float
        Spin speed ``Omega`` [rad/s] (the gyroscopic coupling ``Omega J_p``).

    Returns
    -------
    control.StateSpace
        Continuous, 4 current inputs [A] (``i_x_A`` ...), 4 displacement outputs [m].

    Raises
    ------
    SystemTypeError, ParameterError
        As for :func:`rotor_mechanics`.

    Examples
    --------
    >>> import math
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import ROTOR_DEFAULT, rotor_force_model
    >>> p = ROTOR_DEFAULT
    >>> poles = np.sort(rotor_force_model(p).poles().real)[4:]      # the unstable ones
    >>> bool(np.allclose(poles, [math.sqrt(2 * p.bearing.kx / p.mass)] * 2
    ...                  + [math.sqrt(2 * p.a**2 * p.bearing.kx / p.Jt)] * 2))
    True
    """
    p = _check(params)
    M, G = rotor_mechanics(p, speed)
    Mi = np.linalg.inv(M)
    kx, ki = p.bearing.kx, p.bearing.ki
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [kx * Mi, -Mi @ G]])
    B = np.vstack([np.zeros((4, 4)), ki * Mi])
    C = np.hstack([np.eye(4), np.zeros((4, 4))])
    return ct.ss(A, B, C, np.zeros((4, 4)), inputs=[f"i_{s}" for s in AXES],
                 outputs=list(AXES), name="rotor_force")


def rotor_matrices(params: RotorParameters = ROTOR_DEFAULT, speed: float = 0.0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the voltage-driven rotor, state ``[q, q', i]`` (12 states).

    The matrices of :func:`rotor_linear_model` (``D = 0``), for code that builds its own
    model (e.g. with an added sensor filter).

    Parameters
    ----------
    params : RotorParameters
        The rotor and its bearings (default :data:`ROTOR_DEFAULT`).
    speed : float
        Spin speed ``Omega`` [rad/s] (the gyroscopic coupling ``Omega J_p``).

    Returns
    -------
    A : numpy.ndarray, shape (12, 12)
    B : numpy.ndarray, shape (12, 4)
        Coil voltages [V] in.
    C : numpy.ndarray, shape (4, 12)
        Bearing displacements [m] out.

    Raises
    ------
    SystemTypeError, ParameterError
        As for :func:`rotor_mechanics`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import ROTOR_DEFAULT, rotor_matrices
    >>> A, B, C = rotor_matrices()
    >>> A.shape, B.shape, C.shape
    ((12, 12), (12, 4), (4, 12))
    >>> bool(np.allclose(B[8:], np.eye(4) / ROTOR_DEFAULT.bearing.Ls))   # Ls di/dt = u ...
    True
    """
    p = _check(params)
    M, G = rotor_mechanics(p, speed)
    Mi = np.linalg.inv(M)
    bp = p.bearing
    Z, eye = np.zeros((4, 4)), np.eye(4)
    A = np.block([[Z, eye, Z],
                  [bp.kx * Mi, -Mi @ G, bp.ki * Mi],
                  [Z, -bp.ke / bp.Ls * eye, -bp.R / bp.Ls * eye]])
    B = np.vstack([Z, Z, eye / bp.Ls])
    C = np.hstack([eye, Z, Z])
    return A, B, C


def rotor_linear_model(params: RotorParameters = ROTOR_DEFAULT, speed: float = 0.0
                       ) -> ct.StateSpace:
    """The linearized rotor as ``control.StateSpace``: 4 coil voltages in, 4 displacements out.

    Parameters
    ----------
    params : RotorParameters
        The rotor and its bearings (default :data:`ROTOR_DEFAULT`).
    speed : float
        Spin speed ``Omega`` [rad/s] (the gyroscopic coupling ``Omega J_p``).

    Returns
    -------
    control.StateSpace
        Continuous, inputs ``u_x_A ...`` [V], outputs ``x_A ...`` [m], 12 named states.

    Raises
    ------
    SystemTypeError, ParameterError
        As for :func:`rotor_mechanics`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.apps.rotor import rotor_linear_model
    >>> sys = rotor_linear_model()
    >>> sys.ninputs, sys.noutputs, sys.nstates
    (4, 4, 12)
    >>> bool(np.max(sys.poles().real) > 0)          # open-loop unstable
    True
    """
    A, B, C = rotor_matrices(params, speed)
    states = [f"{s}" for s in AXES] + [f"v_{s}" for s in AXES] + [f"i_{s}" for s in AXES]
    return ct.ss(A, B, C, np.zeros((4, 4)), inputs=[f"u_{s}" for s in AXES],
                 outputs=list(AXES), states=states, name="rotor")


def whirl_frequencies(params: RotorParameters = ROTOR_DEFAULT, speed: float = 0.0, *,
                      stiffness: float) -> tuple[float, float]:
    """Forward and backward tilt whirl ``(w_f, w_b)`` [rad/s] on a positive bearing stiffness.

    Closed form for a symmetric rotor (``a = b``) on isotropic springs ``k`` per bearing
    axis: the tilt stiffness is ``k_r = 2 a^2 k`` and ``-J_t w^2 + Omega J_p w + k_r = 0``
    gives ``w = (+-Omega J_p + sqrt(Omega^2 J_p^2 + 4 J_t k_r)) / (2 J_t)`` (the Campbell
    diagram of a rigid rotor; Genta 2005, *Dynamics of Rotating Systems*).

    Parameters
    ----------
    params : RotorParameters
        The rotor and its bearings (default :data:`ROTOR_DEFAULT`).
    speed : float
        Spin speed ``Omega`` [rad/s] (the gyroscopic coupling ``Omega J_p``).
    stiffness : float
        Positive bearing stiffness ``k`` per axis [N/m] (keyword-only).

    Returns
    -------
    w_f, w_b : float
        Forward and backward whirl [rad/s]; ``w_f - w_b = Omega J_p / J_t``.

    Raises
    ------
    ParameterError
        ``a != b``, or ``stiffness`` is not positive.

    Examples
    --------
    >>> import math
    >>> from liftedilc.apps.rotor import ROTOR_DEFAULT, whirl_frequencies
    >>> p = ROTOR_DEFAULT
    >>> w_f, w_b = whirl_frequencies(p, 0.0, stiffness=1e5)        # at standstill
    >>> bool(math.isclose(w_f, math.sqrt(2 * p.a**2 * 1e5 / p.Jt))), w_f == w_b
    (True, True)
    >>> w_f, w_b = whirl_frequencies(p, 1000.0, stiffness=1e5)
    >>> bool(math.isclose(w_f - w_b, 1000.0 * p.Jp / p.Jt))
    True
    """
    p = _check(params)
    omega = _speed(speed)
    k = as_positive(stiffness, "stiffness")
    if not math.isclose(p.a, p.b):
        raise ParameterError(f"the closed form needs a = b, got a={p.a!r}, b={p.b!r}")
    kr = 2 * p.a**2 * k
    g = omega * p.Jp
    root = math.sqrt(g * g + 4 * p.Jt * kr)
    return (g + root) / (2 * p.Jt), (root - g) / (2 * p.Jt)


__all__ = ["AXES", "STEEL_DENSITY", "RotorParameters", "ROTOR_DEFAULT", "rotor_mechanics",
           "rotor_force_model", "rotor_matrices", "rotor_linear_model", "whirl_frequencies"]
