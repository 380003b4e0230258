"""The console: data shown as text, never as markup; results tables printed whole.

Labels, messages, file names, suite notes and exception texts are data. `safe_text` turns any of
them into a rich `Text` (which rich never parses for markup, links or emoji) of one line, with
control characters escaped (`bench.text.clean_line`: no ESC, CR or BEL reaches the terminal) and
cut to `MAX_SHOWN_BYTES`; `print_line` prints one such line. Every table cell, title and line of
the CLI that holds data goes through them; our own styling is a `style`, never markup in a
string.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rich.console import Console
from rich.measure import Measurement
from rich.text import Text

from bench.text import clean_line

MAX_TABLE_WIDTH = 400  # beyond this a table is wrapped by rich rather than by the terminal
MAX_SHOWN_BYTES = 4096  # of one value on the console: the results files keep the whole text


def safe_text(value: object, style: str = "", limit: int = MAX_SHOWN_BYTES) -> Text:
    """`value` (a `Text` is kept as it is) as one line of plain text for rich."""
    if isinstance(value, Text):
        return value
    return Text(clean_line(str(value), limit, "the files keep the whole text"), style=style)


def safe_cells(values: Iterable[object]) -> list[Text]:
    """Table cells from data (`Text` cells, our own styled ones, are kept)."""
    return [safe_text(v) for v in values]


def print_line(console: Console, value: object, style: str = "") -> None:
    """Print `value` as one line of data (wrapped by the terminal, never by rich)."""
    console.print(safe_text(value, style), soft_wrap=True, highlight=False)


def print_whole(console: Console, table: Any) -> None:
    """Print `table` at its natural width even on a narrow console: a name or number cut to
    "24.…" is a value lost (the terminal wraps the long lines instead)."""
    natural = Measurement.get(console, console.options.update(width=10_000), table).maximum
    width = console.width
    console.width = max(width, min(natural, MAX_TABLE_WIDTH))
    try:
        console.print(table)
    finally:
        console.width = width
