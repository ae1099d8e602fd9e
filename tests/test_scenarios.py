"""Tests of the bearing presets: the published audit, the physical design, reproduce."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import TrialMap, simulate_lifted
from liftedilc.apps.amb import audit_published, load_preset, reproduce_report_text
from liftedilc.apps.amb.presets import PRESET_NAMES
from liftedilc.errors import InvalidChoiceError, ObserverError, UnstableLoopError


def test_presets_load_and_expose_their_parts():
    for name in PRESET_NAMES:
        sc = load_preset(name)
        assert sc.name == name and sc.N == 1000 and sc.dt == 1e-5
        assert set(sc.references) == {"step", "harmonic"}
        assert sc.references["step"].shape == (1001,)
        with pytest.raises(ValueError):
            sc.references["step"][0] = 1.0            # read-only
    with pytest.raises(InvalidChoiceError, match="tang2019-physical"):
        load_preset("tang2019")


def test_published_preset_fails_loudly():
    sc = load_preset("tang2019-published")
    assert sc.observer is None and "687.9" in sc.observer_error
    with pytest.raises(ObserverError, match="687.9"):
        sc.scheme("composite")
    with pytest.raises(UnstableLoopError):
        sc.trial_map("classical")
    a = audit_published(sc)
    assert np.any(np.abs(a.loop_poles_z) > 1)
    assert_allclose(np.max(a.loop_poles_s.real), 201.6, rtol=1e-3)
    assert np.max(a.observer_eigenvalues.real) > 600
    assert a.R_sup > 1.0
    assert abs(a.R_grid[-1, 1] - 1) < 1e-9               # |T(jw)| -> 1
    assert 0 < 1 - a.rho_T < 1e-12
    assert 1.0 < a.norm_T < 1.01


def test_physical_preset_matches_the_prototype_and_rejects_disturbance():
    sc = load_preset("tang2019-physical")
    tm = sc.trial_map("composite")
    assert isinstance(tm, TrialMap) and isinstance(tm.T, np.ndarray)
    assert np.linalg.norm(tm.T, 2) <= 1 + 1e-12
    h = sc.simulate("classical", "harmonic")
    # Independent prototype (docs/paper-corrections.md, section 9): 9.2e-6, 5.7e-6, 4.1e-6,
    # 2.5e-6 m.
    assert_allclose(h.norms()[[2, 5, 10, 30]], [9.2e-6, 5.7e-6, 4.1e-6, 2.5e-6], rtol=0.03)
    zero = np.zeros(sc.N + 1)
    ec = simulate_lifted(sc.trial_map("classical"), zero, sc.disturbance, 30).errors[-1]
    ek = simulate_lifted(tm, zero, sc.disturbance, 30).errors[-1]
    late = slice(900, None)
    # Independent prototype (docs/paper-corrections.md, section 8): ~8e-10 m, classical.
    assert_allclose(np.abs(ec[late]).max(), 8e-10, rtol=0.1)
    assert np.abs(ec[late]).max() > 100 * np.abs(ek[late]).max()
    assert np.linalg.norm(ek) < np.linalg.norm(ec)


def test_reproduce_text_states_the_failures_with_numbers():
    text = reproduce_report_text(time_domain=False, nonlinear=False)
    for needle in ("Non-stabilizing P", "201.6", "Non-Hurwitz L", "687.9", "R < 1",
                   "rho(T) = 1 - 3.26", "||T||_2 = 1.0002", "harmonic   30", "ratio"):
        assert needle in text, needle
