"""Figure helpers: one consistent style; functions take ``ax=None`` and return Axes."""

from condyle.plots.fits import plot_ellipse_fit
from condyle.plots.style import paper_style, use_agg_if_headless

__all__ = ["paper_style", "plot_ellipse_fit", "use_agg_if_headless"]
