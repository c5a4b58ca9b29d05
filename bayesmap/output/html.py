"""Building blocks of the HTML reports, a run's (:mod:`bayesmap.output.report`) and a campaign's.

:func:`figure_png` renders a figure to the PNG bytes that a report writes next to itself and
embeds as a data URI; :func:`html_table` lays out a table.  The templates' style sheets
define the cell classes used here: ``l`` (left-aligned; other cells are right-aligned)
and, in the campaign's, ``good`` and ``bad``.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Collection, Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["figure_png", "html_table"]


def figure_png(fig: Figure, *, dpi: int) -> bytes:
    """The figure as PNG bytes at ``dpi``; the figure is closed."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def html_table(head: Sequence[str], rows: Iterable[Sequence[str]], *, left: Collection[int] = (0,),
               cell_class: Callable[[int, str], str | None] | None = None) -> str:
    """A ``<table>``: a header row, then one row per entry of ``rows``.

    Cells and headers are HTML, inserted as given: escape text first (``html.escape``).
    The columns whose indices are in ``left`` get class ``l``; ``cell_class(column, cell)``,
    if given, overrides a body cell's class where it returns a string.
    """
    def cell(tag: str, i: int, c: str) -> str:
        cls = "l" if i in left else None
        if tag == "td" and cell_class is not None:
            cls = cell_class(i, c) or cls
        return f'<{tag} class="{cls}">{c}</{tag}>' if cls else f"<{tag}>{c}</{tag}>"

    th = "".join(cell("th", i, h) for i, h in enumerate(head))
    body = "".join("<tr>" + "".join(cell("td", i, c) for i, c in enumerate(r)) + "</tr>"
                   for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"
