"""The bearing's nonlinear trial in one call against the per-sample scheme and scipy.

``AMBNonlinearPlant.closed_loop_trial`` runs a whole trial of the nonlinear bearing under
the discrete controller; the references are the per-sample loop over
:meth:`AMBNonlinearPlant.step` (the scheme it replaces in ``simulate_bearing``) and, for
the integration itself, ``scipy.integrate.solve_ivp`` at tight tolerance on the same held
voltages.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from liftedilc.apps.amb import AMB_DEFAULT, AMBNonlinearPlant
from liftedilc.apps.amb.robust import bearing_loop
from liftedilc.apps.amb.signals import paper_harmonic_reference
from liftedilc.errors import PhysicalLimitError


def _controller(loop):
    K = loop.loop.controller
    return (np.asarray(K.A, float), np.asarray(K.B, float)[:, 0],
            np.asarray(K.C, float)[0], float(np.asarray(K.D)[0, 0]))


def _per_sample(plant, rho, noise, ctrl):
    """The loop of ``simulate_bearing`` before the one-call trial (numpy per sample)."""
    Ak, Bk, Ck, dk = ctrl
    x, xc = np.zeros(3), np.zeros(Ak.shape[0])
    y, v, i = np.empty(rho.size + 1), np.empty(rho.size), np.empty(rho.size)
    for n in range(rho.size):
        y[n] = plant.output(x)
        ek = rho[n] - y[n] - noise[n]
        v[n] = Ck @ xc + dk * ek
        xc = Ak @ xc + Bk * ek
        i[n] = x[2]
        x = plant.step(x, v[n], 0.0)
    y[-1] = x[0]
    return y, v, i


@pytest.mark.parametrize("mass, amplitude, sigma", [(1.0, 1e-5, 1e-7), (0.7, 5e-5, 0.0),
                                                    (1.8, 5e-5, 1e-6)])
def test_one_call_trial_matches_the_per_sample_scheme(mass, amplitude, sigma):
    params = dataclasses.replace(AMB_DEFAULT, mass=AMB_DEFAULT.mass * mass)
    loop = bearing_loop()
    plant = AMBNonlinearPlant(params, dt=1e-5)
    n = 600
    rho = paper_harmonic_reference(n - 1, dt=1e-5, amplitude=amplitude)
    noise = sigma * np.random.default_rng(3).standard_normal(n)
    ctrl = _controller(loop)
    ref = _per_sample(plant, rho, noise, ctrl)
    new = plant.closed_loop_trial(rho, noise, ctrl)
    for a, b in zip(new, ref, strict=True):
        assert a.shape == b.shape
        # the same operations on floats; only the controller's dot products may round
        # differently (BLAS), a stable loop keeps that at rounding level
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))
    assert np.max(np.abs(ref[0])) > 0.2 * amplitude  # the rotor moves: not a trivial run


def test_one_call_trial_against_solve_ivp():
    """RK4 with 4 substeps per 10 us sample against scipy's DOP853 at rtol 1e-12."""
    params = AMB_DEFAULT
    plant = AMBNonlinearPlant(params, dt=1e-5)
    n = 300
    rho = paper_harmonic_reference(n - 1, dt=1e-5, amplitude=5e-5)
    y, v, cur = plant.closed_loop_trial(rho, np.zeros(n), _controller(bearing_loop()))
    p = params

    def f(t, s, u):
        x, vel, i = s
        force = p.K / 4 * (((p.i0 + i) / (p.x0 - x)) ** 2 - ((p.i0 - i) / (p.x0 + x)) ** 2)
        return [vel, force / p.mass, (u - p.R * i - p.ke * vel) / p.Ls]

    s = np.zeros(3)
    xs = [0.0]
    for k in range(n):
        # the same held voltages: the integration error alone (the loop does not feed back)
        sol = solve_ivp(f, (0.0, 1e-5), s, args=(v[k],), method="DOP853", rtol=1e-12,
                        atol=1e-18)
        s = sol.y[:, -1]
        xs.append(s[0])
        if k + 1 < n:
            assert abs(s[2] - cur[k + 1]) <= 1e-7 * np.max(np.abs(cur)) + 1e-12
    xs = np.array(xs)
    assert np.max(np.abs(xs - y)) <= 1e-9 * np.max(np.abs(y))   # measured 6.7e-12


def test_one_call_trial_names_the_sample_at_the_magnet():
    plant = AMBNonlinearPlant(AMB_DEFAULT, dt=1e-5)
    rho = np.full(400, 2e-3)                     # beyond the 0.78 mm gap
    with pytest.raises(PhysicalLimitError, match=r"sample -5: .*touches the magnet|sample "
                                                 r"\d+: .*touches the magnet"):
        plant.closed_loop_trial(rho, np.zeros(400), _controller(bearing_loop()),
                                first_sample=-5)
