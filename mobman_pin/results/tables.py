"""The package's tables: the one markdown table writer of its reports
(``mobman reproduce``'s tables, the tuning studies', a sweep's report,
``mobman compare``'s) and the one CSV writer (a run's ``NAME.csv``).

Text in either may come from someone else (a joint name from a URDF, a
value from a sweep folder's rows), so every cell is escaped where it is
written:

- *Markdown* (:func:`markdown_cell`, :func:`markdown_text`): ``|`` becomes
  ``\\|``, ``<`` ``&lt;``, ``>`` ``&gt;`` (but in ``>=``, which no tag can
  use once every ``<`` is escaped: the tables' "t >= 10 s"), ``&`` ``&amp;``
  where it would start a character reference (``&lt;``, ``&#60;``), ``](``
  ``]\\(`` (no inline link or image, which a page would fetch), and every
  line break a space. A cell can then hold no raw HTML, no autolink, no
  heading and no second row; the markup the reports mean (``**bold**``,
  backticks) is left as it is.
- *CSV* (:func:`write_csv`): RFC 4180 quoting (the ``csv`` module: a cell
  with a comma, a quote or a line break is quoted, its quotes doubled), and
  a cell that a spreadsheet would read as a formula (starting with ``=``,
  ``+``, ``-``, ``@``, a tab or a carriage return) and is not a number gets
  a leading apostrophe: ``'=HYPERLINK(...)``; ``-1.5`` stays a number.
"""

from __future__ import annotations

import csv
import re
from typing import IO, Iterable, Sequence

import numpy as np

#: Every character a markdown reader takes as a line break (and Python's
#: ``str.splitlines``): a cell is one line.
_LINE_BREAKS = re.compile("[\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]")

#: A ``|`` with the backslashes before it: those are doubled (each one
#: literal) and the pipe escaped, so no backslash can unescape it.
_PIPE = re.compile(r"(\\*)\|")

#: An ``&`` that starts a character reference (``&lt;``, ``&#60;``, ``&#x3c;``).
_REFERENCE = re.compile(r"&(?=#[0-9]{1,7};|#[xX][0-9a-fA-F]{1,6};|[A-Za-z][A-Za-z0-9]{0,31};)")

#: ``>`` that may close a tag or open a quote; ``>=`` cannot once ``<`` is escaped.
_GREATER = re.compile(r">(?!=)")


def markdown_text(text: object) -> str:
    """``text`` as one line of markdown that holds no raw HTML, no
    autolink, no link or image and no line break (see the module's
    docstring); emphasis and code spans are left as they are."""
    one_line = _LINE_BREAKS.sub(" ", str(text))
    escaped = _REFERENCE.sub("&amp;", one_line).replace("<", "&lt;")
    escaped = _GREATER.sub("&gt;", escaped).replace("](", "]\\(")
    return _PIPE.sub(lambda match: 2 * match[1] + "\\|", escaped)


def markdown_cell(cell: object) -> str:
    """One cell of a markdown table (:func:`markdown_text`: it cannot end
    its cell or its row either)."""
    return markdown_text(cell)


def markdown_table(header: Sequence[object], rows: Iterable[Sequence[object]]) -> list[str]:
    """The lines of a markdown table: the header, its rule and one line per
    row. Cells are text already formatted (numbers with their units' digits),
    escaped here (:func:`markdown_cell`); an empty cell is written as one
    space, ``| |``."""

    def line(cells: Sequence[object]) -> str:
        return "|" + "".join(f" {text} |" if (text := markdown_cell(cell)) else " |" for cell in cells)

    return [line(header), "|" + "---|" * len(header), *(line(row) for row in rows)]


#: A CSV cell that is a number (a spreadsheet reads it as one; never neutralised).
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|(?i:nan|inf|infinity))")

#: How a cell that a spreadsheet would read as a formula starts.
_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(value: object) -> str:
    """One CSV cell's text: a float as ``%.9g``, anything else as text with
    a leading apostrophe when a spreadsheet would run it as a formula (it
    starts with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return and is
    not a number). Quoting is the writer's (:func:`write_csv`)."""
    if isinstance(value, float):
        return f"{value:.9g}"
    text = str(value)
    if text.startswith(_FORMULA_STARTS) and not _NUMBER.fullmatch(text):
        return "'" + text
    return text


def write_csv(handle: IO[str], header: Sequence[object], rows: Iterable[Sequence[object]] | np.ndarray) -> None:
    """Write a CSV table: the header, then one line per row, every cell
    through :func:`csv_cell` and quoted per RFC 4180 (lines end with
    ``\\n``; ``handle`` is a text file opened with ``newline=""`` or a
    temporary file of :func:`mobman_pin.results.result.atomic_write`).
    ``rows`` may be a 2-D float array (a run's series), whose cells are
    numbers, never quoted: formatted a block of rows at a time, the same
    text about three times faster."""
    writer = csv.writer(handle, lineterminator="\n")
    writer.writerow([csv_cell(cell) for cell in header])
    if isinstance(rows, np.ndarray) and rows.ndim == 2 and rows.dtype == np.float64:
        line = ",".join(["%.9g"] * rows.shape[1]) + "\n"  # csv_cell's float, row by row
        for first in range(0, len(rows), _CSV_BLOCK):
            block = rows[first : first + _CSV_BLOCK]
            handle.write((line * len(block)) % tuple(block.ravel().tolist()))
        return
    writer.writerows([csv_cell(cell) for cell in row] for row in rows)


#: Rows of a float table formatted at once by :func:`write_csv`.
_CSV_BLOCK = 4096
