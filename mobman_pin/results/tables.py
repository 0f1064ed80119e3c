"""The one markdown table writer of the package's reports (``mobman
reproduce``'s tables and the observer tuning study's)."""

from __future__ import annotations


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """The lines of a markdown table: the header, its rule and one line per
    row. Cells are text already formatted (numbers with their units' digits);
    an empty cell is written as one space, ``| |``."""

    def line(cells: list[str]) -> str:
        return "|" + "".join(f" {cell} |" if cell else " |" for cell in cells)

    return [line(header), "|" + "---|" * len(header), *(line(row) for row in rows)]
