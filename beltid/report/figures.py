"""Shared matplotlib set-up: a non-interactive backend (the toolkit runs in batch jobs and pipes)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402


def new_figure(nrows=1, ncols=1, **kw):
    return plt.subplots(nrows, ncols, **kw)


def save(fig, path):
    """Save and close; the file format follows the extension (png, pdf, svg)."""
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
