"""The one markdown table writer: header, rule, rows; an empty cell is one space."""

from mobman_pin.results.tables import markdown_table


def test_a_table_is_its_header_its_rule_and_its_rows():
    assert markdown_table(["a", "b [mm]", "c"], [["1", "2.50", ""], ["x", "", "y"]]) == [
        "| a | b [mm] | c |",
        "|---|---|---|",
        "| 1 | 2.50 | |",
        "| x | | y |",
    ]
    assert markdown_table(["only"], []) == ["| only |", "|---|"]
