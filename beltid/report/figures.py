"""Shared matplotlib set-up: figures on the Agg canvas directly (no pyplot state, no display), so
that they work in batch jobs, pipes and tests; constrained layout so that labels, offset texts and
titles of neighbouring panels do not overlap."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure


def new_figure(width=8.0, height=6.0) -> Figure:
    """An empty Figure (inches) with constrained layout on an Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path, dpi=120) -> None:
    """Write ``fig`` to ``path``; the format follows the extension (png, pdf, svg)."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.savefig(str(path), dpi=dpi)


def relative_luminance(color) -> float:
    """WCAG relative luminance (0 black .. 1 white) of a matplotlib colour."""
    rgb = np.asarray(to_rgba(color)[:3], float)
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return float(lin @ [0.2126, 0.7152, 0.0722])


def text_colour_on(background) -> str:
    """Black or white, whichever contrasts more with ``background`` (WCAG contrast ratio)."""
    lum = relative_luminance(background)
    return "black" if (lum + 0.05) / 0.05 >= 1.05 / (lum + 0.05) else "white"


def scaled(values, unit: str):
    """Values and unit with an SI prefix chosen so the largest magnitude is in [1, 1000)
    (the scale goes into the axis label instead of an offset text such as ``1e-3``)."""
    prefixes = {-12: "p", -9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M"}
    v = np.asarray(values, float)
    top = np.nanmax(np.abs(v)) if v.size and np.isfinite(v).any() else 0.0
    if not top:
        return v, unit, 1.0
    e = int(np.clip(3 * np.floor(np.log10(top) / 3), -12, 6))
    return v / 10.0**e, f"{prefixes[e]}{unit}", 10.0**e


__all__ = ["new_figure", "save", "relative_luminance", "text_colour_on", "scaled"]
