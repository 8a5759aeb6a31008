"""The packaged figure style (used by every condyle figure)."""

from __future__ import annotations

import contextlib
import os

PAPER_RC = {
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "lines.linewidth": 1.4,
    "axes.prop_cycle": "cycler(color=['#1f4e79', '#c0392b', '#27ae60', '#8e44ad', "
    "'#e67e22', '#16a085', '#7f8c8d', '#d35400', '#2c3e50', '#f1c40f', '#34495e'])",
}


def use_agg_if_headless() -> None:
    """Select the non-interactive Agg backend when there is no display."""
    import matplotlib

    if not os.environ.get("DISPLAY") and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")


@contextlib.contextmanager
def paper_style():
    """Context manager applying condyle's figure style."""
    import matplotlib as mpl

    with mpl.rc_context(PAPER_RC):
        yield
