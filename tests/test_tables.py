"""The package's table writers: markdown (header, rule, rows; an empty cell
is one space) and CSV, each escaping every cell it writes."""

import csv
import io
import re
from pathlib import Path

import pytest

from mobman_pin.results.tables import csv_cell, markdown_table, write_csv

ROOT = Path(__file__).resolve().parents[1]


def test_a_table_is_its_header_its_rule_and_its_rows():
    assert markdown_table(["a", "b [mm]", "c"], [["1", "2.50", ""], ["x", "", "y"]]) == [
        "| a | b [mm] | c |",
        "|---|---|---|",
        "| 1 | 2.50 | |",
        "| x | | y |",
    ]
    assert markdown_table(["only"], []) == ["| only |", "|---|"]


# ------------------------------------------------------- cells from someone else
HOSTILE_CELLS = [
    "<script>alert(1)</script>",
    "</td></tr></table><img src=x onerror=alert(1)>",
    "a | b | c",
    "x\n# a heading\n<b>bold</b>",
    "line\r\nbreak\u2028and\u2029more",
    "&lt;script&gt; &#60;b&#62; &#x3c;i&#x3e;",
    "![tracker](http://example.invalid/t.png) [click](javascript:alert(1))",
    "<http://example.invalid/autolink>",
    "a\\|b",
]


def _cells(line: str) -> list[str]:
    """The cells of a table line as written: split on the pipes no backslash escapes."""
    import re

    return re.split(r"(?<!\\)(?:\\\\)*\|", line)[1:-1]


def _unescaped(cell: str) -> str:
    """A written cell's text: each escaped pipe a pipe, the backslashes before it halved."""
    return re.sub(r"((?:\\\\)*)\\\|", lambda match: match[1][: len(match[1]) // 2] + "|", cell)


def test_a_cell_cannot_hold_html_a_link_a_heading_or_another_row():
    rows = [[cell, "x"] for cell in HOSTILE_CELLS]
    lines = markdown_table(["name", "value"], rows)
    assert len(lines) == 2 + len(HOSTILE_CELLS)  # no cell breaks its line
    for line in lines:
        assert "<" not in line and "](" not in line
        assert len(_cells(line)) == 2, line  # no cell ends its cell early or adds one
    assert lines[2] == "| &lt;script&gt;alert(1)&lt;/script&gt; | x |"
    assert lines[7] == "| &amp;lt;script&amp;gt; &amp;#60;b&amp;#62; &amp;#x3c;i&amp;#x3e; | x |"
    assert lines[10] == "| a\\\\\\|b | x |"  # the backslash is kept, the pipe still escaped


def test_hostile_cells_render_as_their_text():
    """Rendered by Python-Markdown (the documentation site's), each cell is
    its text in one cell of one row: no element, no link, no image."""
    markdown = pytest.importorskip("markdown")
    import html

    page = markdown.markdown(
        "\n".join(markdown_table(["name", "value"], [[c, "x"] for c in HOSTILE_CELLS])), extensions=["tables"]
    )
    assert page.count("<tr>") == 1 + len(HOSTILE_CELLS) and page.count("<td>") == 2 * len(HOSTILE_CELLS)
    for tag in ("<script", "<img", "<b>", "<a ", "<h1", "<i>"):
        assert tag not in page, tag
    cells = [html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", page)][::2]
    assert cells[0] == "<script>alert(1)</script>"
    assert cells[3] == "x # a heading <b>bold</b>"
    assert cells[5] == "&lt;script&gt; &#60;b&#62; &#x3c;i&#x3e;"


def test_the_markup_the_reports_mean_is_kept():
    assert markdown_table(["a", "t >= 10 s"], [["14.81 **(best)**", "`paper_impact`"], ["x & y", "a -> b"]]) == [
        "| a | t >= 10 s |",
        "|---|---|",
        "| 14.81 **(best)** | `paper_impact` |",
        "| x & y | a -&gt; b |",
    ]


def _committed_tables():
    """Every table line of the committed reports, with its page."""
    pages = [*sorted((ROOT / "docs" / "reproduction").glob("*.md")), *sorted(ROOT.glob("docs/sweep*/report.md"))]
    assert len(pages) >= 4
    for page in pages:
        for line in page.read_text().splitlines():
            if line.startswith("|") and not line.startswith("|---"):
                yield page, line


def test_every_committed_table_is_what_the_writer_writes():
    """Escaping changes no table the reports committed (docs/reproduction/,
    docs/sweep*/): each line is markdown_table's line of its own cells."""
    lines = 0
    for page, line in _committed_tables():
        cells = [_unescaped(cell[1:-1]) if cell != " " else "" for cell in _cells(line)]
        assert markdown_table(cells, [])[0] == line, (page, line)
        lines += 1
    assert lines > 50


# --------------------------------------------------------------------- CSV
@pytest.mark.parametrize(
    "value, written",
    [
        ("=HYPERLINK(1)", "'=HYPERLINK(1)"),
        ("+1+1", "'+1+1"),
        ("-x", "'-x"),
        ("@SUM(A1)", "'@SUM(A1)"),
        ("\tcmd", "'\tcmd"),
        ("\r=1", "'\r=1"),
        ("-1.5", "-1.5"),
        ("+2e-3", "+2e-3"),
        ("-inf", "-inf"),
        ("tau_=x", "tau_=x"),
        (-1.5, "-1.5"),
        (float("nan"), "nan"),
        (0.1 + 0.2, "0.3"),  # 9 significant digits
    ],
)
def test_a_csv_cell_is_never_a_formula(value, written):
    assert csv_cell(value) == written


def test_a_csv_table_reads_back_cell_for_cell():
    header = ['tau_a,b"=HYPERLINK(1)', "=cmd|' /C calc'!A0", "line\nbreak", "t"]
    handle = io.StringIO(newline="")
    write_csv(handle, header, [[1.0, -2.5, float("inf"), 3e-12]])
    back = list(csv.reader(io.StringIO(handle.getvalue(), newline="")))
    assert back == [
        ['tau_a,b"=HYPERLINK(1)', "'=cmd|' /C calc'!A0", "line\nbreak", "t"],
        ["1", "-2.5", "inf", "3e-12"],
    ]
    assert handle.getvalue().startswith('"tau_a,b""=HYPERLINK(1)",')


def test_a_float_table_is_written_as_its_rows_cell_by_cell():
    """The block formatter of a run's series writes the text csv_cell and the
    csv module write for the same rows (every edge of %.9g), over more rows than one block."""
    import numpy as np

    from mobman_pin.results import tables

    rng = np.random.default_rng(7)
    table = rng.normal(scale=10.0, size=(tables._CSV_BLOCK + 5, 6)) * 10.0 ** rng.integers(-300, 300, size=(1, 6))
    table[3] = [np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308]
    header = ["t", "=1+1", "tau_a,b", 'd_"q"', "x", "y"]
    fast, slow = io.StringIO(), io.StringIO()
    write_csv(fast, header, table)
    write_csv(slow, header, table.tolist())
    assert fast.getvalue() == slow.getvalue()
    assert len(fast.getvalue().splitlines()) == len(table) + 1
