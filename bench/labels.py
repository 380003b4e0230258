"""Planner and world labels: what they may contain, and the file names made from them.

A label is display text, never a path. `validate_label` accepts up to `MAX_LABEL_LENGTH`
printable characters: letters, marks, digits, punctuation and symbols of any script (Unicode
categories L, M, N, P, S) and single inner plain spaces (U+0020), so `RRT* (range=500)`,
`aco/pso` and `Tiefsee-Wälder` are fine. It refuses control and format characters (newlines,
tabs, NUL, the bidirectional overrides that make text read backwards), surrogates, private-use
and unassigned code points, line and paragraph separators, every other space (U+00A0 no-break
space, U+3000 ideographic space, ...: `a b` and `a<NBSP>b` would be two labels no screen tells
apart, and one name wherever whitespace is collapsed), leading or trailing spaces and an empty
label. The text is returned in Unicode NFC form, so two spellings of one visible label are one
label.

A label becomes a file name only through `label_stem` / `FileNames`:

- a *plain* label (`[a-z0-9][a-z0-9_-]*`, at most `PLAIN_MAX` characters, no `--`, not a
  Windows device name) is its own stem: `paper`, `aco_pso`;
- any other label gets a readable prefix (lower-cased, every run of other characters replaced
  by `_`, at most `PREFIX_MAX` characters) and `--` and 10 hex digits of its SHA-256:
  `tiny.v1` -> `tiny_v1--5c4f...`, `../../x` -> `x--...`.

Stems are lower case, so they stay distinct on case-insensitive file systems; plain stems never
contain `--` and hashed ones always do, so the two kinds cannot collide; no stem contains a dot,
so `Path.with_suffix` never eats part of one. `FileNames` also checks a set of labels for the
(astronomically unlikely) clash of two hashes.
"""

from __future__ import annotations

import hashlib
import re
import unicodedata
from collections.abc import Callable, Iterable

from bench.errors import ConfigError

MAX_LABEL_LENGTH = 100
PLAIN_MAX = 64
PREFIX_MAX = 40
HASH_DIGITS = 10
_ALLOWED_CATEGORIES = ("L", "M", "N", "P", "S")
_PLAIN = re.compile(r"[a-z0-9][a-z0-9_-]*")
_WINDOWS_DEVICES = frozenset(
    ["con", "prn", "aux", "nul"] + [f"com{i}" for i in range(10)] + [f"lpt{i}" for i in range(10)]
)


def label_problem(text: object) -> str | None:
    """Why `text` is not a valid label, or None when it is one."""
    if not isinstance(text, str):
        return f"must be a string, got {type(text).__name__}"
    if not text:
        return "must not be empty"
    if len(text) > MAX_LABEL_LENGTH:
        return f"must be at most {MAX_LABEL_LENGTH} characters, got {len(text)}"
    for ch in text:
        category = unicodedata.category(ch)
        if ch == " ":
            continue
        if category == "Zs":
            return (f"must not contain the character U+{ord(ch):04X} (a space other than U+0020, "
                    "which looks like one: use a plain space)")
        if not category.startswith(_ALLOWED_CATEGORIES):
            return f"must not contain the character U+{ord(ch):04X} ({_category_name(category)})"
    if text != text.strip():
        return "must not start or end with a space"
    if "  " in text:
        return "must not contain two spaces in a row"
    return None


def _category_name(category: str) -> str:
    names = {"Cc": "a control character", "Cf": "a format character", "Cs": "a surrogate",
             "Co": "a private-use character", "Cn": "an unassigned code point",
             "Zl": "a line separator", "Zp": "a paragraph separator"}
    return names.get(category, f"category {category}")


def validate_label(text: object, what: str = "label") -> str:
    """`text` as a label (NFC-normalised), or a one-line `ConfigError` naming `what`."""
    problem = label_problem(text)
    if problem is not None:
        shown = repr(text)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise ConfigError(f"{what} {shown} {problem}")
    assert isinstance(text, str)
    normal = unicodedata.normalize("NFC", text)
    problem = label_problem(normal)  # NFC can only shorten or keep the text, but be sure
    if problem is not None:
        raise ConfigError(f"{what} {text!r} {problem}")
    return normal


def is_plain(label: str) -> bool:
    """True when `label` is its own file stem (see the module docstring)."""
    return (
        len(label) <= PLAIN_MAX
        and _PLAIN.fullmatch(label) is not None
        and "--" not in label
        and label not in _WINDOWS_DEVICES
    )


def label_stem(label: str) -> str:
    """A safe, unique file stem for `label`: the label itself when plain, else prefix--hash."""
    if is_plain(label):
        return label
    digest = _digest(label)
    ascii_text = unicodedata.normalize("NFKD", label).encode("ascii", "ignore").decode()
    prefix = re.sub(r"[^a-z0-9]+", "_", ascii_text.lower()).strip("_")[:PREFIX_MAX].strip("_")
    return f"{prefix}--{digest}" if prefix else f"label--{digest}"


def _digest(label: str) -> str:
    return hashlib.sha256(label.encode("utf-8", "surrogatepass")).hexdigest()[:HASH_DIGITS]


def distinct_names(labels: Iterable[str], rename: Callable[[str], str]) -> dict[str, str]:
    """Each label's name in a format that restricts names (`rename`: whitespace collapsed,
    control characters escaped, ...), distinct for distinct labels: where `rename` gives two
    labels one name, each label it changed gets `--` and 10 hex digits of its SHA-256 (`a b`
    and `a_b` become `a_b--<hash>` and `a_b`); a label `rename` keeps keeps its name."""
    labels = list(dict.fromkeys(labels))
    first = {label: rename(label) for label in labels}
    shared: dict[str, int] = {}
    for name in first.values():
        shared[name] = shared.get(name, 0) + 1
    out: dict[str, str] = {}
    owner: dict[str, str] = {}
    for label in labels:
        name = first[label]
        if shared[name] > 1 and name != label:
            name = f"{name}--{_digest(label)}"
        if name in owner:  # two SHA-256 prefixes agree: refuse rather than merge
            raise ConfigError(f"labels {owner[name]!r} and {label!r} map to one name {name!r}; rename one")
        out[label], owner[name] = name, label
    return out


class FileNames:
    """Unique, safe file stems for a set of labels (case-insensitively unique)."""

    def __init__(self, labels: Iterable[str] = ()):
        self._stems: dict[str, str] = {}
        self._owner: dict[str, str] = {}
        for label in labels:
            self.add(label)

    def add(self, label: str) -> str:
        if label in self._stems:
            return self._stems[label]
        stem = label_stem(label)
        other = self._owner.get(stem.casefold())
        if other is not None:  # two SHA-256 prefixes agree: refuse rather than overwrite
            raise ConfigError(f"labels {other!r} and {label!r} map to one file name {stem!r}; rename one")
        self._stems[label] = stem
        self._owner[stem.casefold()] = label
        return stem

    def __getitem__(self, label: str) -> str:
        return self._stems[label] if label in self._stems else self.add(label)

    def __contains__(self, label: object) -> bool:
        return label in self._stems

    def items(self) -> list[tuple[str, str]]:
        return list(self._stems.items())


def shorten(text: str, width: int = 40) -> str:
    """`text` cut to `width` characters with an ellipsis (for figure legends and tick labels)."""
    return text if len(text) <= width else text[: width - 1] + "\u2026"


def display_labels(labels: Iterable[str], width: int = 40) -> dict[str, str]:
    """Each label shortened to `width`; labels that would then look alike get " #2", " #3"."""
    out: dict[str, str] = {}
    seen: dict[str, int] = {}
    for label in dict.fromkeys(labels):
        short = shorten(label, width)
        n = seen.get(short, 0) + 1
        seen[short] = n
        out[label] = short if n == 1 else f"{shorten(label, width - 3 - len(str(n)))} #{n}"
    return out


# -- escaping for each output format -------------------------------------------------------------
_MPL_SPECIAL = str.maketrans({"$": r"\$"})


def mpl_text(text: str) -> str:
    """Text for a matplotlib label: `$` escaped, so that mathtext never parses it."""
    return _no_controls(str(text)).translate(_MPL_SPECIAL)


# Characters that can start Markdown markup, HTML or an entity anywhere in a line. `_` is
# escaped only at a word boundary (CommonMark never makes intraword `_` emphasis, so `aco_pso`
# stays readable); `-`, `+`, `.` and digits only mean something at the start of a line, and
# `(`, `)` and `!` only next to a `[` or `]`, which are escaped.
_MD_SPECIAL = re.compile(r"[\\`*{}\[\]<>#|~&$]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")


def _no_controls(text: str) -> str:
    return "".join(
        " " if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp") else ch for ch in text
    )


def md_text(text: object) -> str:
    """Markdown inline text that renders as exactly `text`: no markup, no HTML, one line."""
    return _MD_SPECIAL.sub(lambda m: "\\" + m.group(0), _no_controls(str(text)))
