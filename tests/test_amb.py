"""The AMB model: corrected sign convention, preset, linearization, sampling zeros."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import sampling_zeros
from liftedilc.apps.amb import (
    AMB_DEFAULT,
    amb_linear_model,
    amb_matrices,
    amb_nonlinear_rhs,
    amb_nonlinear_system,
    magnetic_force,
)
from liftedilc.errors import NonFiniteError, ParameterError, PhysicalLimitError, SystemTypeError
from liftedilc.lifting import continuous_relative_degree


def test_default_preset_is_open_loop_unstable():
    poles = amb_linear_model().poles()
    real_unstable = poles[(poles.real > 0)]
    assert real_unstable.size == 1
    # Independent prototype (docs/paper-corrections.md, section 1): +201.6 and
    # -154.4 +- 196.0j 1/s.
    assert_allclose(real_unstable[0].real, 201.6, atol=0.05)
    stable = np.sort_complex(poles[poles.real < 0])
    assert_allclose(stable, [-154.4 - 196.0j, -154.4 + 196.0j], atol=0.05)


def test_relative_degrees():
    sys = amb_linear_model()
    assert continuous_relative_degree(sys, input_indices=0) == 3
    assert continuous_relative_degree(sys, input_indices=1) == 2


def test_linearization_matches_finite_difference_jacobian():
    p = AMB_DEFAULT
    A, Bu, Bd, _ = amb_matrices(p)
    x_eq = np.zeros(3)
    # Central differences with steps scaled to each variable's operating range.
    scales = np.array([p.x0, 1.0, p.i0]) * 1e-5
    J = np.empty((3, 3))
    for k in range(3):
        dx = np.zeros(3)
        dx[k] = scales[k]
        J[:, k] = (amb_nonlinear_rhs(x_eq + dx, 0.0, 0.0, p)
                   - amb_nonlinear_rhs(x_eq - dx, 0.0, 0.0, p)) / (2 * scales[k])
    assert_allclose(J, A, rtol=1e-6, atol=0)
    du = 1e-3
    Ju = (amb_nonlinear_rhs(x_eq, du, 0.0, p) - amb_nonlinear_rhs(x_eq, -du, 0.0, p)) / (2 * du)
    Jd = (amb_nonlinear_rhs(x_eq, 0.0, du, p) - amb_nonlinear_rhs(x_eq, 0.0, -du, p)) / (2 * du)
    assert_allclose(Ju, Bu[:, 0], rtol=1e-6, atol=0)
    assert_allclose(Jd, Bd[:, 0], rtol=1e-6, atol=0)


def test_negative_stiffness_sign():
    # A displacement towards magnet 1 increases the pull of magnet 1: force has the sign of x.
    assert magnetic_force(1e-5, 0.0) > 0
    assert magnetic_force(-1e-5, 0.0) < 0
    assert magnetic_force(0.0, 0.1) > 0
    assert magnetic_force(0.0, 0.0) == 0.0


def test_sampling_zeros_at_fast_sampling():
    z = sampling_zeros(amb_linear_model(), dt=1e-5, input_indices=0)
    # Roots of z^2 + 4 z + 1 (ZOH of a relative-degree-3 plant as Ts -> 0).
    assert_allclose(np.sort(z.real), [-2 - np.sqrt(3), -2 + np.sqrt(3)], atol=5e-3)
    assert np.all(np.abs(z.imag) < 1e-9)


def test_nonlinear_system_agrees_with_rhs():
    sys = amb_nonlinear_system()
    s = np.array([1e-5, 1e-3, 0.01])
    assert_allclose(sys.updfcn(0.0, s, np.array([0.5, 0.1]), {}),
                    amb_nonlinear_rhs(s, 0.5, 0.1))


def test_user_parameters_and_provenance():
    p = replace(AMB_DEFAULT, mass=2.0, inductance=0.01)
    assert p.Ls == 0.01 and p.mass == 2.0
    assert_allclose(AMB_DEFAULT.Ls, AMB_DEFAULT.K / (2 * AMB_DEFAULT.x0))
    assert "assumed" in AMB_DEFAULT.provenance["resistance"]


@pytest.mark.parametrize("field, value, exc, match", [
    ("mass", -1.0, ParameterError, "mass must be > 0, got -1.0"),
    ("x0", float("nan"), NonFiniteError, "x0 must be finite"),
    ("turns", "many", SystemTypeError, "turns must be a real number"),
    ("pole_angle_deg", 95.0, ParameterError, "pole_angle_deg must be in"),
    ("pole_angle_deg", "steep", SystemTypeError, "pole_angle_deg must be a real number"),
    ("inductance", 0.0, ParameterError, "inductance must be > 0"),
])
def test_bad_parameters(field, value, exc, match):
    with pytest.raises(exc, match=match):
        replace(AMB_DEFAULT, **{field: value})


def test_force_outside_gap_raises():
    with pytest.raises(PhysicalLimitError, match="touches the magnet"):
        magnetic_force(AMB_DEFAULT.x0, 0.0)
    with pytest.raises(PhysicalLimitError, match="reaches the air gap"):
        magnetic_force([0.0, -1.01 * AMB_DEFAULT.x0], 0.0)
    with pytest.raises(SystemTypeError, match="AMBParameters"):
        amb_matrices({"mass": 1.0})
