"""Rich display of results in notebooks (Jupyter calls ``_repr_html_``): small HTML
tables built from (label, value) rows, escaped, styled inline so they read the same in
JupyterLab, VS Code and a saved notebook."""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Sequence

_TABLE = (
    '<table style="border-collapse:collapse;font-size:12px;text-align:left">'
    '<caption style="caption-side:top;text-align:left;font-weight:bold">{caption}'
    "</caption>{head}{body}</table>"
)
_CELL = 'style="padding:1px 10px 1px 0;border-bottom:1px solid #ddd"'


def fmt(v, digits: int = 4) -> str:
    """A number to ``digits`` significant digits; NaN as an em dash."""
    if isinstance(v, bool) or v is None:
        return "—" if v is None else str(v)
    if isinstance(v, int):
        return str(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "—" if not math.isfinite(f) else f"{f:.{digits}g}"


def table(
    rows: Iterable[Sequence[object]],
    *,
    caption: str = "",
    header: Sequence[str] | None = None,
    notes: Iterable[str] = (),
) -> str:
    """An HTML table: one ``<tr>`` per row (each cell escaped; numbers formatted with
    :func:`fmt`), an optional header row and notes below."""
    head = ""
    if header:
        head = "<tr>" + "".join(f"<th {_CELL}>{html.escape(h)}</th>" for h in header)
        head += "</tr>"
    body = "".join(
        "<tr>"
        + "".join(
            f"<td {_CELL}>{html.escape(c if isinstance(c, str) else fmt(c))}</td>"
            for c in row
        )
        + "</tr>"
        for row in rows
    )
    out = _TABLE.format(caption=html.escape(caption), head=head, body=body)
    for n in notes:
        out += f'<div style="font-size:11px;color:#555">{html.escape(n)}</div>'
    return out


def frame_html(df, caption: str, max_rows: int = 12) -> str:
    """A DataFrame's first and last rows as HTML under a caption."""
    return (
        f"<div><b>{html.escape(caption)}</b>"
        + df.to_html(max_rows=max_rows, index=False, float_format=lambda v: fmt(v))
        + "</div>"
    )
