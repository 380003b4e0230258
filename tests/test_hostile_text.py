"""Text is data (issue 19, item 3): every string from a plugin or a file is stored as valid
Unicode with its control characters escaped and at most 64 KiB, and reaches the console as plain
text, never markup or terminal escapes.

A campaign whose planners, metric and labels carry lone surrogates, rich markup, escape
sequences, CR, NUL and a 100 MB message finishes (rc 0), its journal stays small and valid UTF-8,
and `--resume`, `bench report` and `bench export` work on it; a journal written before this (with
lone surrogates in it) is still readable; the sanitiser's properties hold for any text."""

from __future__ import annotations

import io
import json
import sqlite3
import unicodedata
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bench.text import MAX_TEXT_BYTES, clean_line, clean_text, valid_unicode
from tests.plugins.hostile_text import HUGE_CHARACTERS
from tests.test_hostile_plugins import PLUGINS, bench

PLUGIN_ARGS = ["--plugin", str(PLUGINS / "faulty.py"), "--plugin", str(PLUGINS / "hostile_text.py")]
LABELS = ["[/]", "$\\frac{1}{0}$ ../../x", "[link=http://x]me[/link]"]  # of t_over
WORLD_LABEL = "[bold]../w $x$ [/]"
HOSTILE = ["x_surrogates", "x_markup", "x_escapes", "x_huge", "x_raises"]
TRIALS = 2


def _experiment(path: Path) -> Path:
    lines = ['name = "hostile-text"', f"trials = {TRIALS}", "time_limit = 5.0", "jobs = 2"]
    lines += [f'[[planners]]\nid = "t_over"\nlabel = {json.dumps(label)}' for label in LABELS]
    lines += [f'[[planners]]\nid = "{p}"' for p in HOSTILE]
    lines += [f'[[worlds]]\nid = "test_hills"\nlabel = {json.dumps(WORLD_LABEL)}']
    path.write_text("\n".join(lines) + "\n")
    return path


def _assert_plain_console(proc) -> None:
    """No raw escape, CR, BEL or NUL from the data, and no markup interpreted."""
    for stream in (proc.stdout, proc.stderr):
        assert not any(c in stream for c in "\x1b\r\x07\x00"), repr(stream[:2000])
        assert "MarkupError" not in stream and "Traceback" not in stream


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("text")
    proc = bench(*PLUGIN_ARGS, "run", str(_experiment(root / "e.toml")), cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = root / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    return root, run_dir, proc


def test_the_campaign_finishes_and_the_console_shows_the_text_as_text(campaign) -> None:
    _, _, proc = campaign
    _assert_plain_console(proc)
    for label in LABELS:  # in the tables, as they are
        assert label in proc.stdout
    assert "[/] [link=http://x]click[/link] [bold red]loud[/] [/yellow]" in proc.stderr  # a failure line
    assert "\\x1b[2J\\x1b[31mred" in proc.stderr and "\\rOVERWRITTEN \\x00 \\x07 \\u202eevil" in proc.stderr
    assert max(len(line) for line in proc.stderr.splitlines()) < 5000  # a 100 MB message is cut here too


def test_rows_hold_valid_escaped_capped_text(campaign) -> None:
    _, run_dir, _ = campaign
    rows = pd.read_parquet(run_dir / "runs.parquet").set_index(["planner", "trial"])
    assert len(rows) == TRIALS * (len(LABELS) + len(HOSTILE))
    assert set(rows.loc[LABELS, "status"]) == {"exact"} and rows.loc[LABELS, "success"].all()
    assert set(rows.loc["x_markup", "status"]) == {"exact"}
    assert set(rows.loc["x_raises", "status"]) == {"error"}  # the planner's own failure, not ours
    error = rows["error"]
    assert all(e.startswith("lone \ufffd and \ufffd, a pair \U0001f600") for e in error.loc["x_surrogates"])
    assert all(e.startswith("\\x1b[2J\\x1b[31mred\\x1b[0m \\x1b]8;;http://x\\x07link") for e in error.loc["x_escapes"])
    assert all(e.startswith("planner raised RuntimeError: lone \ufffd") and "\\x1b[2J" in e
               for e in error.loc["x_raises"])
    for e in error.loc["x_huge"]:
        assert e.startswith("begin xxx") and e.endswith(f"cut: {HUGE_CHARACTERS + 10:,} characters in all; "
                                                         "the whole text is in the trial's log]")
    for column in ("error", "x_note"):
        for text in rows[column]:
            assert len(text.encode("utf-8")) <= MAX_TEXT_BYTES and clean_text(text) == text
    assert all(n.startswith("lone \ufffd") and "cut: " in n for n in rows["x_note"])


def test_the_journal_is_small_valid_utf8_and_the_logs_keep_the_whole_text(campaign) -> None:
    _, run_dir, _ = campaign
    journal = (run_dir / "trials.jsonl").read_bytes()
    assert len(journal) < 4 * 2**20  # 315 MB before
    for line in journal.decode("utf-8").splitlines():  # strict: no invalid bytes
        for value in json.loads(line)["row"].values():
            if isinstance(value, str):
                value.encode("utf-8")  # no lone surrogate
                assert not any(c in value for c in "\x1b\r\x00\x07")
    logs = [p.read_text("utf-8", "replace") for p in (run_dir / "logs").glob("*.log")]
    huge = [t for t in logs if "error: the whole text (" in t]
    assert len(huge) == TRIALS and all(len(t) < 1_100_000 and "begin xxxx" in t for t in huge)
    schema = json.loads((run_dir / "schema.json").read_text())
    doc = next(c["doc"] for c in schema if c["name"] == "x_note")
    assert "\x1b" not in doc and "\\x1b[2J" in doc


def test_resume_report_and_export_work(campaign) -> None:
    root, run_dir, _ = campaign
    again = bench(*PLUGIN_ARGS, "run", "--resume", str(run_dir), cwd=root)
    assert again.returncode == 0 and "Nothing to resume" in again.stdout, again.stderr[-2000:]
    _assert_plain_console(again)
    report = bench("report", str(run_dir), "-o", str(root / "report"), cwd=root)
    assert report.returncode == 0, report.stderr[-2000:]
    assert (root / "report" / "report.html").is_file()
    db = root / "arena.db"
    export = bench("export", str(run_dir), "--format", "ompl-db", "-o", str(db), cwd=root)
    assert export.returncode == 0, export.stderr[-2000:]
    names = {r[0] for r in sqlite3.connect(db).execute("SELECT name FROM plannerConfigs")}
    assert names == {*LABELS, *HOSTILE}


def test_a_journal_with_lone_surrogates_from_an_older_version_is_readable(tmp_path) -> None:
    from bench.schema import RowSchema, harness_columns
    from bench.storage import encode_record, load_tables, write_tables

    schema = RowSchema(harness_columns())
    row = schema.empty_row()
    row.update(run_key="k1", planner="p", world="w", trial=1, status="failed", error="bad \ud800 text")
    (tmp_path / "trials.jsonl").write_bytes(encode_record(row, None, None))  # as it was written
    assert b"\\ud800" in (tmp_path / "trials.jsonl").read_bytes()
    assert write_tables(tmp_path) == 1
    assert list(load_tables(tmp_path).trials["error"]) == ["bad \ufffd text"]
    proc = bench("report", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]


# -- the sanitiser and the console -------------------------------------------------------------------
def _controls(c: str) -> bool:
    """A character that moves the cursor, rings, erases or reorders text on a terminal."""
    bidi = 0x202A <= ord(c) <= 0x202E or 0x2066 <= ord(c) <= 0x2069 or c in "\u200e\u200f\u061c"
    return unicodedata.category(c) in ("Cc", "Cs", "Zl", "Zp") or bidi


@given(st.text(alphabet=st.characters(codec=None), max_size=300), st.integers(80, 2000))
def test_clean_text_is_valid_escaped_capped_and_idempotent(text: str, limit: int) -> None:
    for clean in (clean_text, clean_line):
        out = clean(text, limit)
        assert len(out.encode("utf-8")) <= limit  # strict: no surrogate left
        assert clean(out, limit) == out
        allowed = "\t\n" if clean is clean_text else ""
        assert not [c for c in out if c not in allowed and _controls(c)]
        if len(text) * 4 <= limit and text.isprintable():
            assert out == text


def test_valid_unicode_joins_pairs_and_replaces_lone_surrogates() -> None:
    assert valid_unicode("a\ud83d\ude00b\ud800") == "a\U0001f600b\ufffd"
    assert valid_unicode("plain") == "plain"


def test_safe_text_never_becomes_markup_or_an_escape_even_on_a_terminal() -> None:
    from rich.console import Console
    from rich.table import Table

    from bench.console import print_line, safe_cells, safe_text
    from tests.plugins.hostile_text import ESCAPES, MARKUP

    stream = io.StringIO()
    console = Console(file=stream, force_terminal=True, color_system="truecolor", width=100)
    print_line(console, f"{MARKUP} {ESCAPES}", "yellow")
    table = Table(title=safe_text(MARKUP))
    table.add_column(safe_text("[/]"))
    table.add_row(*safe_cells([ESCAPES]))
    console.print(table)
    shown = stream.getvalue()
    assert "\x1b]8;" not in shown  # no hyperlink (OSC 8)
    assert not any(s in shown for s in ("\x1b[2J", "\x1b[31m", "\r", "\x00", "\x07", "\u202e"))
    assert "[link=http://x]click[/link]" in shown and "[/yellow]" in shown


def test_the_results_tables_and_failure_lines_print_hostile_labels_and_messages_as_text(tmp_path, monkeypatch) -> None:
    """`print_tables` (the end of every `bench run`) on a terminal: a `[/]` label or message
    was a MarkupError (rc 1 after a finished campaign), `[link=...]` a hyperlink, and an escape
    in a message reached the terminal."""
    from rich.console import Console

    from bench import cli
    from bench.report.synthetic import write_results
    from tests.plugins.hostile_text import ESCAPES, MARKUP

    trials = pd.read_parquet(write_results(tmp_path / "run", planners=["aco", "rrtstar"], trials=3)
                             / "runs.parquet")
    trials["planner"] = trials["planner"].map({"aco": "[/]", "rrtstar": "[link=http://x]me[/link]"})
    trials["world"] = "[bold]w[/]"
    trials["error"] = f"{MARKUP} {ESCAPES}"
    streams = {name: io.StringIO() for name in ("out", "err")}
    for name, stream in streams.items():
        monkeypatch.setattr(cli, name, Console(file=stream, force_terminal=True, color_system="truecolor",
                                               width=200))
    cli.print_tables(trials)
    shown = streams["out"].getvalue() + streams["err"].getvalue()
    assert "\x1b]8;" not in shown and not any(s in shown for s in ("\x1b[2J", "\r", "\x00", "\x07"))
    assert "[/]" in streams["out"].getvalue() and "[link=http://x]me[/link]" in streams["out"].getvalue()
    assert "[bold]w[/]" in streams["out"].getvalue()
    assert "[/yellow]" in streams["err"].getvalue() and "\\x1b[2J" in streams["err"].getvalue()


def test_a_string_column_caps_and_cleans_what_a_plugin_gives_it() -> None:
    from bench.schema import Column

    column = Column("note", "string", "a note")
    huge = column.coerce("y" * HUGE_CHARACTERS)
    assert len(huge.encode()) <= MAX_TEXT_BYTES and huge.endswith(f"cut: {HUGE_CHARACTERS:,} characters in all]")
    assert column.coerce("a\ud800\x1b[31m") == "a\ufffd\\x1b[31m"
    assert Column("doc", "string", "\x1b[2Jtext").doc == "\\x1b[2Jtext"
