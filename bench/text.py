"""Text from plugins and files, made safe to store and to show: the one sanitiser of the project.

A planner's message, an exception's text, a metric's string, a suite's note are data, not
markup and not terminal commands. Every such string enters a row through `Column.coerce`
(`bench.schema`), which calls `clean_text`, and reaches the console through
`bench.console.safe_text`, which calls `clean_line`. Both:

- make the text valid Unicode: a surrogate pair becomes its character, a lone surrogate
  (`"\\ud800"`, which UTF-8 cannot encode) becomes U+FFFD;
- escape control characters as Python does (`\\x1b`, `\\r`, `\\x00`, `\\x07`, `\\u2028`): C0
  and C1 controls, DEL, line and paragraph separators and the bidirectional marks, overrides
  and isolates (which make text read backwards). `clean_text` keeps tab and newline (a message
  may have lines); `clean_line` escapes them too (one value, one line);
- cap the text at `limit` UTF-8 bytes (`MAX_TEXT_BYTES`, 64 KiB, by default), ending it with a
  note of how long it was.

Both are idempotent, and a short printable string is returned as it is (the common case costs
one `isprintable`). See docs/inputs-and-limits.md.
"""

from __future__ import annotations

import re

MAX_TEXT_BYTES = 64 * 1024  # a message or a string value of a row
_CONTROLS = "\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069"
_ESCAPE_KEEPING_LINES = re.compile(f"[{_CONTROLS}]")
_ESCAPE_ALL = re.compile(f"[\t\n{_CONTROLS}]")
_SURROGATE = re.compile("[\ud800-\udfff]")


def valid_unicode(text: str) -> str:
    """`text` with surrogate pairs joined and lone surrogates replaced by U+FFFD."""
    if _SURROGATE.search(text) is None:
        return text
    return text.encode("utf-16-le", "surrogatepass").decode("utf-16-le", "replace")


def _escape(match: re.Match[str]) -> str:
    return match.group().encode("unicode_escape").decode("ascii")


def _clean(text: str, limit: int, note: str, pattern: re.Pattern[str]) -> str:
    if not isinstance(text, str):
        text = str(text)
    if len(text) <= limit // 4 and text.isprintable():  # 4 bytes a character at most
        return text
    head = text[: limit + 1]  # no more characters than that can fit in `limit` bytes
    cleaned = pattern.sub(_escape, valid_unicode(head))
    data = cleaned.encode("utf-8")
    if len(data) <= limit and len(head) == len(text):
        return cleaned
    tail = f" [... cut: {len(text):,} characters in all{'; ' + note if note else ''}]"
    keep = max(limit - len(tail.encode("utf-8")), 0)
    return data[:keep].decode("utf-8", "ignore") + tail


def clean_text(text: str, limit: int = MAX_TEXT_BYTES, note: str = "") -> str:
    """`text` as it may be stored: valid Unicode, control characters but tab and newline
    escaped, at most `limit` UTF-8 bytes (a cut text ends with its length and `note`)."""
    return _clean(text, limit, note, _ESCAPE_KEEPING_LINES)


def clean_line(text: str, limit: int = MAX_TEXT_BYTES, note: str = "") -> str:
    """`text` as one line: as `clean_text`, with tab and newline escaped too."""
    return _clean(text, limit, note, _ESCAPE_ALL)


def fits(text: str, limit: int = MAX_TEXT_BYTES) -> bool:
    """True when `text` needs no cut at `limit` bytes (escapes may still lengthen it a little)."""
    return len(text) <= limit // 4 or len(text.encode("utf-8", "surrogatepass")) <= limit
