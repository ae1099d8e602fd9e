"""Tests of the plots: figures carry the right data, save atomically, never block."""

import control as ct
import matplotlib
import numpy as np
import pytest
from numpy.testing import assert_allclose

from liftedilc import CausalToeplitz, Toeplitz
from liftedilc.certification import certify, ultimate_bound
from liftedilc.errors import DimensionError, OutputExistsError, SystemTypeError
from liftedilc.operators.frequency import frequency_response_grid as frequency_response
from liftedilc.operators.statespace import realization
from liftedilc.reporting.plots import (
    figure_png,
    plot_bode,
    plot_error_norms,
    plot_frequency_response,
    plot_singular_values,
    save_figure,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _T(N=120):
    a = 0.8
    return CausalToeplitz(0.9 * (1 - a) * a ** np.arange(N),
                          realization=realization(a, 1.0, 0.9 * (1 - a) * a, 0.9 * (1 - a)))


def test_frequency_response_against_direct_evaluation():
    T = _T()
    w, H = frequency_response(T, 257)
    direct = np.exp(-1j * np.outer(w, np.arange(T.N))) @ T.column
    assert_allclose(H, direct, atol=1e-13)
    # Two-sided Toeplitz: the lead taps are non-causal offsets.
    Q = Toeplitz([0.25, 0.5, 0.25], 1, 10)
    w, H = frequency_response(Q, 9)
    assert_allclose(H, 0.5 + 0.5 * np.cos(w), atol=1e-14)


def test_frequency_plot_draws_response_and_bounds(tmp_path):
    backend = matplotlib.get_backend()
    T = _T()
    cert = certify(T)
    fig = plot_frequency_response(T, certificate=cert, dt=1e-3)
    ax = fig.axes[0]
    ydata = ax.lines[0].get_ydata()
    w, H = frequency_response(T, len(ydata))
    assert_allclose(ydata, np.abs(H))
    levels = {round(float(line.get_ydata()[0]), 12) for line in ax.lines[1:]}
    assert round(cert.upper, 12) in levels and 1.0 in levels
    assert ax.get_xlabel() == "frequency [Hz]"
    p = save_figure(fig, tmp_path / "freq.png")
    assert p.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(OutputExistsError):
        save_figure(fig, p)
    save_figure(fig, p, force=True)
    # No pyplot figure was created (never blocks, leaves the user's state alone).
    import matplotlib.pyplot as plt
    assert plt.get_fignums() == []
    assert matplotlib.get_backend() == backend  # the user's backend is left alone


def test_singular_values_plot():
    T = _T(60)
    fig = plot_singular_values(T)
    y = fig.axes[0].lines[0].get_ydata()
    assert_allclose(y, np.linalg.svd(T.to_dense(), compute_uv=False), rtol=1e-12)
    fig = plot_singular_values(np.array([0.5, 2.0, 1.0]))
    assert_allclose(fig.axes[0].lines[0].get_ydata(), [2.0, 1.0, 0.5])
    with pytest.raises(DimensionError, match="SVD_PLOT_MAX_N"):
        plot_singular_values(CausalToeplitz(np.ones(3000)))


def test_error_norms_plot():
    b = ultimate_bound(0.5, 0.1, 1.0, 5)
    fig = plot_error_norms({"classical": b * 0.9, "composite": b * 0.5},
                           bounds={"classical bound": b})
    lines = fig.axes[0].lines
    assert len(lines) == 3
    assert_allclose(lines[2].get_ydata(), b)
    assert figure_png(fig)[:8] == PNG_MAGIC


def test_bode_plot():
    dt = 1e-3
    sys = ct.sample_system(ct.tf([1.0], [0.01, 1.0]), dt)
    fig = plot_bode({"system": sys, "taps": [0.5, 0.5]}, dt=dt, n_points=64)
    mag_sys = fig.axes[0].lines[0].get_ydata()
    w = np.linspace(np.pi / 64, np.pi, 64)
    ref = ct.frequency_response(sys, w / dt).complex.reshape(-1)
    assert_allclose(mag_sys, 20 * np.log10(np.abs(ref)), atol=1e-9)
    mag_taps = fig.axes[0].lines[1].get_ydata()
    assert_allclose(mag_taps, 20 * np.log10(np.abs(np.cos(w / 2))), atol=1e-9)
    with pytest.raises(SystemTypeError, match="discrete"):
        plot_bode({"c": ct.tf([1.0], [1.0, 1.0])})
    with pytest.raises(SystemTypeError, match="non-empty dict"):
        plot_bode([1.0])


def test_certificate_plot():
    cert = certify(_T())
    fig = cert.plot()
    assert "monotonic" in fig.axes[0].get_title()


def _panel_figure(n=1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    return fig, fig.subplots(n, 1, squeeze=False)[:, 0]


def test_every_plot_draws_into_a_given_axes():
    T = _T(60)
    fig, (ax,) = _panel_figure()
    assert plot_frequency_response(T, ax=ax, n_points=33) is fig
    w = np.linspace(0.0, np.pi, 33)
    direct = np.exp(-1j * np.outer(w, np.arange(T.N))) @ T.column
    assert_allclose(ax.lines[0].get_ydata(), np.abs(direct), atol=1e-13)
    assert len(fig.axes) == 1

    fig, (ax,) = _panel_figure()
    assert plot_singular_values(T, ax=ax) is fig
    assert_allclose(ax.lines[0].get_ydata(), np.linalg.svd(T.to_dense(), compute_uv=False),
                    rtol=1e-12)

    fig, (ax,) = _panel_figure()
    assert plot_error_norms([1.0, 0.5], bounds=[1.0, 0.7], ax=ax) is fig
    assert [list(line.get_ydata()) for line in ax.lines] == [[1.0, 0.5], [1.0, 0.7]]

    fig, axes = _panel_figure(2)
    assert plot_bode({"taps": [0.5, 0.5]}, n_points=16, ax=axes) is fig
    w = np.linspace(np.pi / 16, np.pi, 16)
    # 0.5 + 0.5 z^-1 = z^-1/2 cos(w/2): magnitude cos(w/2), phase -w/2 (w = pi is the zero).
    assert_allclose(axes[0].lines[0].get_ydata()[:-1], 20 * np.log10(np.cos(w[:-1] / 2)),
                    atol=1e-9)
    assert_allclose(axes[1].lines[0].get_ydata()[:-1], -np.degrees(w[:-1] / 2), atol=1e-9)
    assert len(fig.axes) == 2


def test_plots_refuse_what_they_cannot_draw_into():
    fig, axes = _panel_figure(3)
    with pytest.raises(SystemTypeError, match="sequence of 2 matplotlib Axes"):
        plot_bode({"taps": [1.0]}, ax=axes)
    with pytest.raises(SystemTypeError, match="matplotlib Axes"):
        plot_error_norms([1.0], ax="left")
    # A dense matrix has no frequency response: the plot says so instead of guessing.
    from liftedilc.operators import as_operator

    with pytest.raises(SystemTypeError, match="Toeplitz"):
        plot_frequency_response(as_operator(np.eye(3)))


def test_one_frequency_response_for_siso_and_mimo_systems():
    # The MIMO response against numpy solves, the SISO one is its 1 x 1 case.
    import control as ct

    from liftedilc.operators.frequency import frequency_response as fr

    G = ct.c2d(ct.ss(np.diag([-50.0, -80.0]), [[1.0, 0.2], [0.0, 1.0]],
                     [[1.0, 0.4], [0.2, 1.0], [0.0, 1.0]], np.zeros((3, 2))), 1e-3)
    w = np.linspace(0, np.pi, 50)
    ref = np.array([np.asarray(G.C) @ np.linalg.solve(z * np.eye(2) - np.asarray(G.A),
                                                      np.asarray(G.B)) for z in np.exp(1j * w)])
    H = fr(G, w)
    assert H.shape == (50, 3, 2)
    assert_allclose(H, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert_allclose(fr(G[1, 0], w), ref[:, 1, 0], rtol=0, atol=1e-12 * np.abs(ref).max())
    import liftedilc.reporting.plots as plots
    assert not hasattr(plots, "frequency_response") or \
        "frequency_response" not in plots.__all__


def test_trial_history_plot_draws_into_the_given_axes():
    import matplotlib.figure

    from liftedilc.simulate import TrialHistory

    errors = np.array([[3.0, 4.0], [0.3, -0.4], [0.03, 0.04]])
    ax = matplotlib.figure.Figure().add_subplot()
    fig = TrialHistory(errors=errors, method="lifted").plot(bound=[6.0, 1.0, 0.1], ax=ax)
    assert fig is ax.figure
    ys = [line.get_ydata() for line in ax.lines]
    assert any(np.allclose(y, [5.0, 0.5, 0.05]) for y in ys)   # ||e_k||_2 by hand
    assert any(np.allclose(y, [6.0, 1.0, 0.1]) for y in ys)
