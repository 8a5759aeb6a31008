"""Writing figures: the one place that picks the backend, applies the style and saves."""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator
from pathlib import Path

__all__ = ["figure_session", "save_figure"]


@contextlib.contextmanager
def figure_session() -> Iterator[None]:
    """Agg when there is no display, and condyle's figure style, for the block."""
    from condyle.plots.style import paper_style, use_agg_if_headless

    use_agg_if_headless()
    with paper_style():
        yield


def save_figure(
    fig, path: str | Path, *, formats: Iterable[str] | None = None, dpi=None
) -> list[Path]:
    """Save ``fig`` to ``path`` (or to ``path`` with each suffix of ``formats``), making
    the folder, then close the figure. Returns the files written."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    targets = [path] if formats is None else [path.with_suffix(f".{e}") for e in formats]
    try:
        for t in targets:
            if dpi:
                fig.savefig(t, dpi=dpi)
            else:
                fig.savefig(t)
    finally:
        plt.close(fig)
    return targets
