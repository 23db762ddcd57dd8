"""Filling a panel's uPlot chart."""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot

__all__ = ["set_plot_data"]


def set_plot_data(plot: viser.GuiUplotHandle, data: tuple[np.ndarray, ...]) -> None:
    """New data (``x``, then the series) with a y range of our own, from 0 to 10 % over the largest finite value:
    uPlot's auto range turns NaN (no contact, frames before a start, a marker's empty frames) into an empty chart,
    a fixed range draws them as gaps. The scales are sent only when they change."""
    finite = np.concatenate([d[np.isfinite(d)] for d in data[1:]])
    top = float(finite.max()) * 1.1 if finite.size and finite.max() > 0 else 1.0
    scales = {"x": viser.uplot.Scale(time=False), "y": viser.uplot.Scale(auto=False, range=(0.0, top))}
    if plot.scales != scales:
        plot.scales = scales
    plot.data = data
