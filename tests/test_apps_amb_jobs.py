"""The bearing's job helpers: plant sets from the scenario, trajectories, certificate notes."""

import math

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc.apps.amb import load_preset
from liftedilc.apps.amb.scenariofile import SynthesisOptions
from liftedilc.apps.amb.synthesize import closed_loop_plants
from liftedilc.errors import InvalidChoiceError, ParameterError


def _hand_plant(p, mass_f=1.0, res_f=1.0):
    """The linear bearing written out from the model's equations (docs/amb-model.md)."""
    K = 4e-7 * math.pi * p.turns**2 * p.area * math.cos(math.radians(p.pole_angle_deg))
    m, R = p.mass * mass_f, p.resistance * res_f
    Ls = K / (2 * p.x0)
    kx, ki = K * p.i0**2 / p.x0**3, K * p.i0 / p.x0**2
    A = [[0, 1, 0], [kx / m, 0, ki / m], [0, -ki / 2 / Ls, -R / Ls]]
    return ct.ss(A, [[0], [0], [1 / Ls]], [[1, 0, 0]], 0)


def test_plant_variants_are_the_perturbed_bearing():
    sc = load_preset("tang2019-physical")
    for mf, rf in ((1.0, 1.0), (1.1, 1.0), (0.9, 1.25)):
        G = sc.plant_variant(mass=mf, resistance=rf)[0, 0]
        ref = _hand_plant(sc.params, mf, rf)
        w = np.array([10.0, 300.0, 5e3])
        assert_allclose(ct.frequency_response(G, w).complex.ravel(),
                        ct.frequency_response(ref, w).complex.ravel(), rtol=1e-12)
    with pytest.raises(ParameterError, match="mass factor"):
        sc.plant_variant(mass=0.0)


def test_closed_loop_plant_set_against_python_control_feedback():
    sc = load_preset("tang2019-physical")
    opts = SynthesisOptions(robust_mass=(0.9, 1.1))
    design, check, labels = closed_loop_plants(sc, opts)
    assert labels == ["mass x1, R x1", "mass x0.9, R x1", "mass x1.1, R x1"]
    assert len(check) == 25
    w = np.array([1e-3, 0.05, 0.5])   # rad/sample
    for (mf, _), Gc in zip([(1.0, 1), (0.9, 1), (1.1, 1)], design, strict=True):
        Gd = ct.c2d(_hand_plant(sc.params, mf), sc.dt, "zoh")
        ref = ct.feedback(Gd * sc.feedback.discrete, 1)
        assert_allclose(ct.frequency_response(Gc, w / sc.dt).complex.ravel(),
                        ct.frequency_response(ref, w / sc.dt).complex.ravel(), rtol=1e-7)
    # The nominal set has one plant and no check set.
    design, check, labels = closed_loop_plants(sc, SynthesisOptions())
    assert len(design) == 1 and check == [] and labels == ["mass x1, R x1"]


def test_trajectories_draw_into_given_axes():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from liftedilc.apps.amb.analysis import analyze_scenario, plot_trajectories
    from liftedilc.apps.amb.presets import build_scenario

    sc = build_scenario("tang2019-physical", N=60, trials=3)
    analysis = analyze_scenario(sc, references=("harmonic",), report_trials=(1, 3))
    fig = Figure()
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1)
    assert plot_trajectories(analysis, "harmonic", ax=axes) is fig
    r = sc.reference("harmonic")[1:]
    y3 = r - analysis.schemes["classical"].histories["harmonic"].errors[3]
    assert_allclose(axes[1].lines[1].get_ydata(), y3 * 1e3)
    assert_allclose(axes[0].lines[0].get_ydata(), r * 1e3)


def test_bad_preset_choices():
    import dataclasses

    from liftedilc.apps.amb.presets import build_scenario

    with pytest.raises(InvalidChoiceError, match="unknown design knob"):
        build_scenario("tang2019-physical", N=50, wcc=1.0)
    with pytest.raises(InvalidChoiceError, match="physical preset only"):
        build_scenario("tang2019-published", N=50, wc=1.0)
    # Eq. 33's exact compensation is improper: no real-time composite scheme uses it.
    sc = dataclasses.replace(load_preset("tang2019-physical"),
                             compensation=load_preset("tang2019-published").compensation)
    with pytest.raises(InvalidChoiceError, match="improper"):
        sc.scheme("composite")


def test_comparisons_refuse_the_unstabilized_preset():
    from liftedilc.apps.amb.synthesize import compare_laws, compensation_comparison

    pub = load_preset("tang2019-published")
    with pytest.raises(InvalidChoiceError, match="needs an inner feedback"):
        compare_laws(pub, design=None)
    with pytest.raises(InvalidChoiceError, match="working observer"):
        compensation_comparison(pub)


def test_synthesize_members_use_the_scenarios_controller():
    """A member of the synthesis' uncertainty against python-control's own interconnection."""
    from liftedilc.apps.amb import AMB_DEFAULT, amb_feedback, amb_linear_model
    from liftedilc.apps.amb.scenariofile import parse_scenario
    from liftedilc.apps.amb.synthesize import _loops

    sf = parse_scenario({"preset": "tang2019-physical", "trial": {"N": 100},
                         "design": {"wc": 2500.0},
                         "synthesis": {"robust_mass": [0.8, 1.2], "loop_delay": 0}})
    nominal, loops = _loops(sf)
    assert len(loops) == 3 * 1 * 2 - 1            # mass grid x R x {no amp, 5 kHz}
    lp = next(x for x in loops if x.mass == 1.2 and x.amplifier_hz)
    p = AMB_DEFAULT.__class__(**{**AMB_DEFAULT.to_dict(), "mass": 1.2 * AMB_DEFAULT.mass})
    wa = 2 * np.pi * 5000.0
    P = amb_linear_model(p)[0, 0] * ct.ss([[-wa]], [[wa]], [[1.0]], [[0.0]])
    K = amb_feedback(AMB_DEFAULT, dt=1e-5, wc=2500.0).discrete
    T = ct.feedback(ct.c2d(P, 1e-5, "zoh") * K, 1)
    w = np.geomspace(1e-3, 1.0, 30) / 1e-5
    assert_allclose(ct.frequency_response(lp.setpoint_to_x, w).complex.ravel(),
                    ct.frequency_response(T, w).complex.ravel(), rtol=1e-6)


def test_lifted_comparison_figures_match_a_sample_by_sample_run():
    """The comparison's lifted tracking figures against simulate_bearing (sample by sample)."""
    import scipy.signal as sig

    from liftedilc.apps.amb import paper_harmonic_reference
    from liftedilc.apps.amb import robust as ar
    from liftedilc.apps.amb.synthesize import _lifted_figures
    from liftedilc.laws.q_filtered import QFilteredLaw

    b, a = sig.butter(2, 1000.0, fs=1e5)

    class Duck:                                     # a Q-filtered P-type law, lead 2
        taps, lead, Q_forward = np.array([0.0, 0.0, 0.5]), 2, ct.tf(b, a, 1e-5)

    N, K = 200, 6
    law = QFilteredLaw(Duck.taps, Duck.lead, N, Q=Duck.Q_forward, zero_phase=True)
    loop = ar.bearing_loop()
    r = paper_harmonic_reference(N, dt=1e-5, amplitude=1e-5)
    figs = _lifted_figures(law.update, ar.bearing_maps(loop, N, Duck.lead), r, sigma=1e-7,
                           trials=K, noise_trials=12, skip=2)
    run = ar.simulate_bearing(Duck(), r, K, loop=loop)
    assert figs["peak_voltage"] == pytest.approx(np.max(np.abs(run.voltage)), rel=1e-7)
    assert figs["error_rms"] == pytest.approx(run.rms("error")[-1], rel=1e-7)
    assert figs["feedback_error_rms"] == pytest.approx(run.rms("error")[0], rel=1e-7)
