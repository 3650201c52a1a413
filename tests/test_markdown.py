"""The one Markdown table helper (modbot/markdown.py) that reports and tools write with."""

from __future__ import annotations

import pytest

from modbot.markdown import markdown_table


def test_a_table_has_its_header_rule_and_rows_and_escapes_cells():
    lines = markdown_table(["fault", "success"], [["weak | joint 3", "80%"], ["a\nb", 1]])
    assert lines == ["| fault | success |", "|---|---|", "| weak \\| joint 3 | 80% |",
                     "| a b | 1 |"]


def test_a_row_of_the_wrong_width_is_refused():
    with pytest.raises(ValueError, match="2 cells, its header 3"):
        markdown_table(["a", "b", "c"], [["1", "2"]])
