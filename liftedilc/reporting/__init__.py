"""Figures (every plot takes ``ax=``) and self-contained HTML reports."""

from .html import Report
from .plots import (
    SVD_PLOT_MAX_N,
    figure_png,
    plot_bode,
    plot_error_norms,
    plot_frequency_response,
    plot_singular_values,
    save_figure,
)

__all__ = ["Report", "SVD_PLOT_MAX_N", "figure_png", "plot_bode", "plot_error_norms",
           "plot_frequency_response", "plot_singular_values", "save_figure"]
