"""Figures (every plot takes ``ax=``) and self-contained HTML reports."""

from .html import Report, number
from .jobs import proven_text, report
from .plots import (
    SVD_PLOT_MAX_N,
    figure_png,
    plot_bode,
    plot_error_norms,
    plot_frequency_response,
    plot_singular_values,
    save_figure,
)

__all__ = ["Report", "number", "proven_text", "report", "SVD_PLOT_MAX_N", "figure_png",
           "plot_bode", "plot_error_norms", "plot_frequency_response", "plot_singular_values",
           "save_figure"]
