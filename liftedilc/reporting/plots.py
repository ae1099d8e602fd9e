"""Figures of certificates and trial histories (matplotlib, Agg, never blocking).

Every ``plot_*`` function takes ``ax=None``: given a matplotlib Axes it draws into it (and returns
the Axes' figure), so a plot can be one panel of the user's own figure; without one it
builds a :class:`matplotlib.figure.Figure` attached to an Agg canvas directly, without
:mod:`matplotlib.pyplot`: no window opens, nothing blocks, and the user's pyplot state and
backend are left alone. Functions return the Figure; save it with :func:`save_figure`
(atomic, refuses to overwrite without ``force``) or get PNG bytes with :func:`figure_png`
(for embedding in an HTML report).

* :func:`plot_frequency_response` -- ``|T(e^{jw})|`` against 1 and the certified bound;
* :func:`plot_singular_values` -- singular values of the lifted ``T_N`` against 1;
* :func:`plot_error_norms` -- ``||e_k||`` per trial against the predicted (ultimate) bound;
* :func:`plot_bode` -- Bode plots of learning filters (columns, operators or systems);
* :func:`plot_sigma_max_response` -- ``sigma_max(T(e^{jw}))`` of a block (MIMO) trial map;
* :func:`plot_channels` -- time-major stacked signals, one panel per channel.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from liftedilc._validate import as_int, as_vector
from liftedilc.errors import DimensionError, SystemTypeError
from liftedilc.operators.base import LiftedOperator, as_operator
from liftedilc.operators.frequency import (
    fir_frequency_response,
    frequency_response,
    frequency_response_grid,
)

#: Largest N for which :func:`plot_singular_values` computes a dense SVD itself.
SVD_PLOT_MAX_N = 2000

#: Largest ratio max/min of singular values drawn on a linear axis (else logarithmic).
NARROW_RANGE = 1.5


def _near_one(x: float) -> str:
    """``x`` to 6 digits, or to 17 when 6 would round it onto the threshold 1."""
    text = f"{x:.6g}"
    return f"{x:.17g}" if float(text) == 1.0 and x != 1.0 else text


def _figure(nrows: int = 1, ncols: int = 1, figsize=(6.4, 4.0), sharex: bool = False):
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def _axes(ax, figsize=(6.4, 4.0)):
    """``(figure, axes)``: the given Axes and its figure, or a new single-panel figure."""
    if ax is None:
        fig, axes = _figure(figsize=figsize)
        return fig, axes[0, 0]
    if not hasattr(ax, "plot") or not hasattr(ax, "figure"):
        raise SystemTypeError(f"ax must be a matplotlib Axes, got {type(ax).__name__}")
    return ax.figure, ax


def axes_column(ax, n: int, figsize=(6.4, 4.0), *, sharex: bool = True) -> tuple[Figure, list]:
    """``(figure, [n Axes])`` for a plot of ``n`` stacked panels.

    ``ax`` is ``None`` (a new ``n x 1`` figure on an Agg canvas, sharing the x axis) or a
    sequence of ``n`` matplotlib Axes to draw into; the figure is that of the first.

    Parameters
    ----------
    ax : sequence of matplotlib Axes or None
        ``n`` Axes to draw into, or ``None`` for a new figure.
    n : int
        Number of panels.
    figsize : tuple of float
        Size in inches of a new figure.
    sharex : bool
        Whether the panels of a new figure share the x axis (keyword-only).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The new figure, or the figure of the first given Axes.
    axes : list of matplotlib Axes
        The ``n`` panels, top to bottom.

    Raises
    ------
    SystemTypeError
        ``ax`` is not a sequence of exactly ``n`` Axes.

    Examples
    --------
    >>> from liftedilc.reporting.plots import axes_column
    >>> fig, axes = axes_column(None, 3)
    >>> len(axes), axes_column(axes, 3)[0] is fig
    (3, True)
    """
    if ax is None:
        fig, axes = _figure(n, 1, figsize=figsize, sharex=sharex)
        return fig, list(axes[:, 0])
    axes = list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != n or not all(hasattr(a, "plot") for a in axes):
        raise SystemTypeError(f"ax must be a sequence of {n} matplotlib Axes, got {ax!r}")
    return axes[0].figure, axes


def figure_png(fig: Figure, *, dpi: int = 110) -> bytes:
    """PNG bytes of a figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (on any canvas).
    dpi : int
        Resolution in dots per inch, keyword-only.

    Returns
    -------
    bytes
        The PNG file's content (e.g. for a base64 ``<img>`` in an HTML report).

    Examples
    --------
    >>> from liftedilc.reporting.plots import figure_png, plot_error_norms
    >>> png = figure_png(plot_error_norms([1.0, 0.5, 0.25]), dpi=50)
    >>> png[:8] == b"\\x89PNG\\r\\n\\x1a\\n"                    # the PNG signature
    True
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_figure(fig: Figure, path: str | os.PathLike, *, force: bool = False,
                dpi: int = 110) -> Path:
    """Write a figure as PNG atomically; refuse to overwrite unless ``force``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        Destination file.
    force : bool
        Overwrite an existing file (keyword-only).
    dpi : int
        Resolution in dots per inch (keyword-only).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is False.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from liftedilc.errors import OutputExistsError
    >>> from liftedilc.reporting.plots import plot_error_norms, save_figure
    >>> fig = plot_error_norms([1.0, 0.5, 0.25])
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = save_figure(fig, Path(tmp) / "norms.png", dpi=50)
    ...     try:
    ...         save_figure(fig, out)
    ...     except OutputExistsError:
    ...         print(out.name, "exists: pass force=True")
    norms.png exists: pass force=True
    """
    from liftedilc.outputs import atomic_write

    return atomic_write(path, figure_png(fig, dpi=dpi), force=force)


def _taps(T) -> tuple[np.ndarray, int]:
    """Filter taps and lead of a Toeplitz operator (``is_toeplitz``) or an array of taps."""
    if isinstance(T, LiftedOperator):
        if not T.is_toeplitz:
            raise SystemTypeError(
                f"a frequency response needs a Toeplitz operator (is_toeplitz), got {T!r}")
        taps, lead = T.toeplitz_taps()
        return np.asarray(taps, dtype=float), int(lead)
    return as_vector(T, "T"), 0


def plot_frequency_response(T, *, certificate=None, n_points: int = 4096,
                            dt: float | None = None, title: str = "",
                            ylabel: str = "|T(e^jw)| [error to error, unitless]",
                            ax=None) -> Figure:
    """``|T(e^{jw})|`` against 1 (and the certified bounds, when given).

    Parameters
    ----------
    T : CausalToeplitz, Toeplitz or array of taps
        The single-channel trial map (causal taps ``[c_0, c_1, ...]`` for an array).
    certificate : Certificate, optional
        Draws the rigorous upper bound (and the N-independent bound) as dashed lines.
    n_points : int
        Grid points on ``[0, pi]``.
    dt : float, optional
        Sample time; the axis is then in Hz instead of rad/sample.
    title : str
        Axes title (a default names the plot).
    ylabel : str
        The magnitude axis (a trial map takes an error to an error: unitless).
    ax : matplotlib Axes, optional
        Draw into this Axes; by default a new figure is made.

    Returns
    -------
    Figure
        The figure drawn into (``ax.figure`` when ``ax`` is given).

    Raises
    ------
    SystemTypeError
        ``T`` is not a Toeplitz operator or an array of taps.

    Examples
    --------
    >>> from liftedilc import CausalToeplitz
    >>> from liftedilc.reporting.plots import plot_frequency_response
    >>> fig = plot_frequency_response(CausalToeplitz([0.5, 0.3, 0.1]))
    >>> len(fig.axes)
    1
    """
    w, H = frequency_response_grid(T, n_points)
    return _against_one(w, np.abs(H), "|T(e^jw)|", certificate, dt, ylabel,
                        title or "Trial map frequency response", ax)


def _against_one(w, y, label: str, certificate, dt, ylabel: str, title: str, ax) -> Figure:
    """A gain curve against 1 and the certificate's bounds (at N, and for every N)."""
    fig, ax = _axes(ax)
    x = w / (2 * np.pi * dt) if dt else w
    ax.plot(x, y, label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label="1 (monotonic threshold)")
    if certificate is not None:
        ax.axhline(certificate.upper, color="C3", ls="--",
                   label=f"certified ||T||_2 <= {_near_one(certificate.upper)}")
        if certificate.sup is not None:
            ax.axhline(certificate.sup, color="C2", ls="-.",
                       label=f"sup over all N <= {_near_one(certificate.sup)}")
    ax.set_xlabel("frequency [Hz]" if dt else "frequency [rad/sample]")
    ax.set_ylabel(ylabel)
    ax.set_xlim(x[0], x[-1])
    ax.set_title(title)
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return fig


def sigma_max_response(T, n_points: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """``(w, sigma_max(T(e^{jw})))`` of a block Toeplitz operator on ``[0, pi]`` (rad/sample).

    ``T`` has ``blocks`` ``(p, m)`` and causal ``(N, p, m)`` matrix taps
    (``toeplitz_taps``); the symbol is their FFT along the time axis.

    Parameters
    ----------
    T : CausalBlockToeplitz
        A block Toeplitz operator (``is_toeplitz`` with ``(N, p, m)`` taps).
    n_points : int
        Grid points on ``[0, pi]``, at least 2.

    Returns
    -------
    w : numpy.ndarray, shape (n_points,)
        Frequencies in rad/sample.
    sigma : numpy.ndarray, shape (n_points,)
        ``sigma_max`` of the ``p x m`` symbol at each ``w``.

    Raises
    ------
    SystemTypeError
        ``T`` is not a Toeplitz operator.
    DimensionError
        Its taps are not ``(N, p, m)`` matrices (a SISO operator: use
        :func:`~liftedilc.operators.frequency.frequency_response_grid`).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalBlockToeplitz
    >>> from liftedilc.reporting.plots import sigma_max_response
    >>> T = CausalBlockToeplitz(np.array([[[0.5, 0.0], [0.0, 0.2]], [[0.0, 0.1], [0.0, 0.0]]]))
    >>> w, s = sigma_max_response(T, 3)
    >>> s.round(4).tolist()
    [0.5117, 0.5117, 0.5117]
    """
    if not (isinstance(T, LiftedOperator) and T.is_toeplitz):
        raise SystemTypeError(f"sigma_max_response needs a block Toeplitz operator, got {T!r}")
    taps, _ = T.toeplitz_taps()
    if np.ndim(taps) != 3:
        raise DimensionError(f"block Toeplitz taps must be (N, p, m), got shape "
                             f"{np.shape(taps)}")
    w, H = frequency_response_grid(T, n_points)
    return w, np.linalg.svd(H, compute_uv=False)[:, 0]


def plot_sigma_max_response(T, *, certificate=None, n_points: int = 4096,
                            dt: float | None = None, title: str = "",
                            ylabel: str = "sigma_max(T(e^jw)) [error to error, unitless]",
                            ax=None) -> Figure:
    """``sigma_max(T(e^{jw}))`` of a block (MIMO) trial map against 1 and the certified bounds.

    The MIMO counterpart of :func:`plot_frequency_response`: the largest singular value of
    the ``p x p`` symbol per frequency (its supremum over ``w`` bounds ``||T_N||_2`` for
    every ``N``, ``docs/theory/mimo.md``).

    Parameters
    ----------
    T : CausalBlockToeplitz
        The block trial map.
    certificate : Certificate, optional
        Draws the certified upper bound (and the N-independent bound) as dashed lines.
    n_points : int
        Grid points on ``[0, pi]``.
    dt : float, optional
        Sample time; the axis is then in Hz instead of rad/sample.
    title, ylabel : str
        Axes title and magnitude label.
    ax : matplotlib Axes, optional
        Draw into this Axes; by default a new figure is made.

    Returns
    -------
    Figure
        The figure drawn into.

    Raises
    ------
    SystemTypeError, DimensionError
        As for :func:`sigma_max_response`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.operators import CausalBlockToeplitz
    >>> from liftedilc.reporting.plots import plot_sigma_max_response
    >>> T = CausalBlockToeplitz(np.array([[[0.5, 0.0], [0.0, 0.2]], [[0.0, 0.1], [0.0, 0.0]]]))
    >>> len(plot_sigma_max_response(T).axes)
    1
    """
    w, s = sigma_max_response(T, n_points)
    return _against_one(w, s, "sigma_max(T(e^jw))", certificate, dt, ylabel,
                        title or "Block trial map: largest singular value of the symbol", ax)


def plot_channels(signals, *, dt: float, channels: int, t0: float = 0.0, title: str = "",
                  ylabel: str = "", ax=None) -> Figure:
    """Time-major stacked signals (``x(t)[i]`` at ``t * channels + i``), one panel per channel.

    ``signals`` maps a label to a vector of ``N * channels`` samples.

    Parameters
    ----------
    signals : dict of str -> array_like
        Label to time-major stacked signal ``[x(0) all channels, x(1) all channels, ...]``.
    dt : float
        Sample time in seconds (keyword-only).
    channels : int
        Number of channels (panels).
    t0 : float
        Time of the first sample in seconds (e.g. the relative-degree shift times ``dt``).
    title, ylabel : str
        Title of the top panel, and the quantity on the y axes (``"ch i"`` is appended).
    ax : sequence of matplotlib Axes, optional
        ``channels`` Axes to draw into; by default a new figure.

    Returns
    -------
    Figure
        The figure drawn into.

    Raises
    ------
    DimensionError
        A signal's length is not a multiple of ``channels``.
    SystemTypeError
        ``ax`` is not a sequence of ``channels`` Axes.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.reporting.plots import plot_channels
    >>> fig = plot_channels({"r": np.arange(6.0)}, dt=0.1, channels=2)
    >>> len(fig.axes)
    2
    """
    channels = as_int(channels, "channels", minimum=1)
    fig, axes = axes_column(ax, channels, figsize=(6.4, 2.2 * channels + 0.8))
    for label, x in signals.items():
        x = np.asarray(x, dtype=float).ravel()
        if x.size % channels:
            raise DimensionError(f"signal {label!r} has {x.size} samples, not a multiple of "
                                 f"{channels} channels")
        X = x.reshape(-1, channels)
        t = t0 + dt * np.arange(X.shape[0])
        for i, a in enumerate(axes):
            a.plot(t, X[:, i], label=label)
    for i, a in enumerate(axes):
        a.set_ylabel(f"{ylabel} ch {i + 1}".strip())
        a.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[0].set_title(title or "Signals per channel")
    axes[-1].set_xlabel("time [s]")
    return fig


def plot_singular_values(T, *, title: str = "", ax=None) -> Figure:
    """Singular values of the lifted trial map ``T_N`` (descending) against 1.

    ``T`` is any operator (dense SVD up to :data:`SVD_PLOT_MAX_N`) or an array of singular
    values. The axis is logarithmic unless all of them lie within a factor
    :data:`NARROW_RANGE` (then linear, readable to the digit). With ``ax`` (a matplotlib
    Axes) the plot is drawn into it; the figure drawn into is returned.

    Parameters
    ----------
    T : LiftedOperator, array_like (2-D) or numpy.ndarray (1-D)
        The trial map, or its singular values (any order).
    title : str
        Axes title (by default the number of rows and the largest singular value).
    ax : matplotlib Axes, optional
        Draw into this Axes; by default a new figure is made.

    Returns
    -------
    Figure
        The figure drawn into.

    Raises
    ------
    DimensionError
        ``T`` has more than :data:`SVD_PLOT_MAX_N` rows (pass its singular values).

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.reporting.plots import plot_singular_values
    >>> fig = plot_singular_values(np.array([2.0, 1.0, 0.5]))
    >>> fig.axes[0].get_yscale()
    'log'
    """
    if isinstance(T, np.ndarray) and T.ndim == 1:
        s = np.sort(as_vector(T, "singular values"))[::-1]
    else:
        N = T.shape[0]
        if N > SVD_PLOT_MAX_N:
            raise DimensionError(
                f"N = {N} > SVD_PLOT_MAX_N = {SVD_PLOT_MAX_N}: pass the singular values "
                "(e.g. certificate.norm['dense']['singular_values']) instead")
        s = np.linalg.svd(as_operator(T).to_dense(), compute_uv=False)
    fig, ax = _axes(ax)
    ax.plot(np.arange(1, len(s) + 1), np.maximum(s, 1e-300), ".", ms=3, label="sigma_i(T)")
    # A log axis makes a spread like [0.9997, 1.0003] unreadable (1.0003 x 10^0 ticks).
    if s[-1] <= 0 or s[0] / s[-1] > NARROW_RANGE:
        ax.set_yscale("log")
    else:
        ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label="1")
    ax.set_xlabel("index i")
    ax.set_ylabel("singular value sigma_i(T) [unitless]")
    # len(s) is the number of rows: N for one channel, N p for a block map.
    ax.set_title(title or f"Singular values of T ({len(s)} rows), max {_near_one(s[0])}")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    return fig


def plot_error_norms(norms, *, bounds=None, title: str = "", ylabel: str = "||e_k||_2",
                     unit: str | None = None, ax=None) -> Figure:
    """Error norm per trial against the predicted bound (log scale).

    Parameters
    ----------
    norms : array_like or dict of name -> array_like
        ``||e_k||`` for ``k = 0..K`` (several series, e.g. classical and composite ILC).
    bounds : array_like or dict of name -> array_like, optional
        Predicted bounds (e.g. :func:`liftedilc.certification.ultimate_bound`), dashed.
    ylabel, unit : str, optional
        The axis label and the error's unit (``"m"``: the label reads ``||e_k||_2 [m]``).
    title : str
        Axes title.
    ax : matplotlib Axes, optional
        Draw into this Axes; by default a new figure is made.

    Returns
    -------
    Figure
        The figure drawn into.

    Raises
    ------
    DimensionError, NonFiniteError
        A series is not a finite non-empty vector.

    Examples
    --------
    >>> from liftedilc.reporting.plots import plot_error_norms
    >>> fig = plot_error_norms([1.0, 0.5, 0.25], bounds=[1.0, 0.6, 0.4])
    >>> len(fig.axes[0].lines)
    2
    """
    series = norms if isinstance(norms, dict) else {"||e_k||": norms}
    bser = {} if bounds is None else (bounds if isinstance(bounds, dict)
                                      else {"predicted bound": bounds})
    fig, ax = _axes(ax)
    for i, (name, vals) in enumerate(series.items()):
        v = as_vector(vals, f"norms[{name!r}]")
        ax.semilogy(np.arange(len(v)), np.maximum(v, 1e-300), "o-", ms=3, color=f"C{i}",
                    label=name)
    for i, (name, vals) in enumerate(bser.items()):
        v = as_vector(vals, f"bounds[{name!r}]")
        ax.semilogy(np.arange(len(v)), np.maximum(v, 1e-300), "--", color=f"C{i}",
                    label=name)
    drawn = np.concatenate([np.ravel(ln.get_ydata()) for ln in ax.lines]) if ax.lines else []
    if len(drawn) and np.min(drawn) > 0 and np.max(drawn) / np.min(drawn) <= NARROW_RANGE:
        ax.set_yscale("linear")     # a few percent on a log axis: unreadable 10^-2 ticks
    ax.set_xlabel("trial k")
    ax.set_ylabel(f"{ylabel} [{unit}]" if unit else ylabel)
    ax.set_title(title or "Error norm per trial")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    return fig


def _filter_response(f, w: np.ndarray) -> np.ndarray:
    """A filter's response at ``w`` (rad/sample), by the one frequency-response routine."""
    import control as ct

    if isinstance(f, (ct.TransferFunction, ct.StateSpace)) and ct.isctime(f, strict=True):
        raise SystemTypeError("plot_bode needs discrete filters (or taps); sample the "
                              "system first (liftedilc.lifting.discretize)")
    if not isinstance(f, (ct.TransferFunction, ct.StateSpace)):
        c, lead = _taps(f)
        return fir_frequency_response(c, lead, w)
    return np.asarray(frequency_response(f, w), dtype=complex).reshape(-1)


def plot_bode(filters, *, dt: float | None = None, n_points: int = 1024,
              title: str = "", units=None, ax=None) -> Figure:
    """Bode plots (magnitude in dB, phase in degrees) of learning filters.

    Parameters
    ----------
    filters : dict of name -> filter
        Each a CausalToeplitz / Toeplitz operator, an array of causal taps, or a discrete
        python-control system.
    dt : float, optional
        Sample time: frequency axis in Hz (log scale) instead of rad/sample.
    n_points : int
        Frequencies on ``(0, pi]``.
    title : str
        Title of the magnitude panel.
    units : str or dict of name -> str, optional
        Each filter's unit (output per input, e.g. ``"V/m"``): the magnitude is in dB
        relative to 1 of that unit. One unit for all goes on the axis; different units go
        into the legend.
    ax : pair of matplotlib Axes, optional
        ``(magnitude, phase)`` Axes to draw into; by default a new two-panel figure.

    Returns
    -------
    Figure
        The figure drawn into.

    Raises
    ------
    SystemTypeError
        ``filters`` is not a non-empty dict, or holds a continuous-time system.

    Examples
    --------
    >>> from liftedilc.reporting.plots import plot_bode
    >>> fig = plot_bode({"L": [0.5, 0.5]})
    >>> len(fig.axes)
    2
    """
    if not isinstance(filters, dict) or not filters:
        raise SystemTypeError("filters must be a non-empty dict of name -> filter")
    w = np.linspace(np.pi / n_points, np.pi, n_points)
    fig, (mag, phase) = axes_column(ax, 2, (6.4, 5.2))
    x = w / (2 * np.pi * dt) if dt else w
    unit_of = (dict.fromkeys(filters, units) if isinstance(units, str) or units is None
               else {n: units.get(n) for n in filters})
    shared = set(unit_of.values())
    shared = shared.pop() if len(shared) == 1 else None
    for name, f in filters.items():
        H = _filter_response(f, w)
        label = name if shared or not unit_of[name] else f"{name} [dB re 1 {unit_of[name]}]"
        with np.errstate(divide="ignore"):
            mag.plot(x, 20 * np.log10(np.abs(H)), label=label)
        phase.plot(x, np.degrees(np.unwrap(np.angle(H))), label=name)
    for a in (mag, phase):
        a.set_xscale("log")
        a.grid(True, which="both", alpha=0.3)
    mag.set_ylabel(f"magnitude [dB re 1 {shared}]" if shared else
                   "magnitude [dB]" if units is None else "magnitude [dB, see legend]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]" if dt else "frequency [rad/sample]")
    mag.set_title(title or "Learning filters")
    mag.legend(loc="best", fontsize="small")
    return fig


__all__ = ["axes_column", "figure_png", "save_figure",
           "plot_frequency_response", "plot_singular_values", "plot_error_norms", "plot_bode",
           "sigma_max_response", "plot_sigma_max_response", "plot_channels",
           "SVD_PLOT_MAX_N", "NARROW_RANGE"]
