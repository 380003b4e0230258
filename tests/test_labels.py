"""Labels: validation, safe and unique file names, and escaping in every report format."""

from __future__ import annotations

import html.parser
import json
import re
import struct
import time
import unicodedata
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bench.errors import ConfigError
from bench.labels import (
    MAX_LABEL_LENGTH,
    FileNames,
    display_labels,
    distinct_names,
    is_plain,
    label_stem,
    md_text,
    validate_label,
)
from bench.report import build_report
from bench.report.synthetic import write_results

HOSTILE_PLANNERS = [
    "../../x",
    "$\\undefinedcmd{x}$",
    "<img src=x onerror=alert(1)>",
    "a&b_%{}",
    "p" * 300,
    "Tiefsee-Wälder ✓ 深海",
    "#1 ~^\\ `tick`",
    "q" * 20_000,
]
STEM = re.compile(r"[a-z0-9_-]+")


# -- validation --------------------------------------------------------------------------------------
@pytest.mark.parametrize("label", ["paper", "aco_pso", "RRT* (range=500)", "aco/pso", "../../x",
                                   "Tiefsee-Wälder", "深海", "a&b_%{}", "x" * MAX_LABEL_LENGTH])
def test_printable_labels_are_valid(label: str) -> None:
    assert validate_label(label) == unicodedata.normalize("NFC", label)


@pytest.mark.parametrize("label, why", [
    ("", "empty"), ("x" * (MAX_LABEL_LENGTH + 1), "at most"), ("a\nb", "U+000A"), ("a\tb", "U+0009"),
    ("nul\0", "U+0000"), ("abc\u202edcba", "U+202E"), ("zero\u200bwidth", "U+200B"), (" lead", "space"),
    ("trail ", "space"), ("two  spaces", "two spaces"), ("line\u2028sep", "U+2028"), (42, "string"),
    ("a\u00a0b", "U+00A0"), ("a\u3000b", "U+3000"), ("thin\u2009space", "U+2009"),
])
def test_bad_labels_are_one_line_config_errors(label: object, why: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(why)) as info:
        validate_label(label, "planner label")
    assert "\n" not in str(info.value) and str(info.value).startswith("planner label")


def test_validation_normalises_to_nfc() -> None:
    decomposed = "Wa\u0308lder"  # a + combining diaeresis
    assert validate_label(decomposed) == "W\u00e4lder"


# -- file names --------------------------------------------------------------------------------------
@given(st.text(max_size=400))
def test_stems_are_safe_for_any_text(label: str) -> None:
    stem = label_stem(label)
    assert STEM.fullmatch(stem) and "." not in stem and len(stem) <= 64
    assert stem == stem.lower()  # unique on case-insensitive file systems
    assert (stem == label) == is_plain(label)
    assert ("--" in stem) != is_plain(label)  # plain and hashed stems can never meet


@given(st.lists(st.text(max_size=30), min_size=2, max_size=30, unique=True))
def test_distinct_labels_get_distinct_stems(labels: list[str]) -> None:
    names = FileNames(labels)
    stems = [names[label] for label in labels]
    assert len({s.casefold() for s in stems}) == len(labels)


def test_the_reported_collisions_are_gone() -> None:
    names = FileNames(["tiny.v1", "tiny.v2", "Tiny.V1", "tiny", "TINY", "con"])
    stems = [names[x] for x in ("tiny.v1", "tiny.v2", "Tiny.V1", "tiny", "TINY", "con")]
    assert len(set(stems)) == 6 and names["tiny"] == "tiny" and names["con"] != "con"
    assert Path(f"table2_{names['tiny.v1']}").with_suffix(".csv").name == f"table2_{names['tiny.v1']}.csv"


@given(st.lists(st.text(max_size=12), min_size=1, max_size=20, unique=True))
def test_distinct_labels_get_distinct_names_in_any_format(labels: list[str]) -> None:
    for rename in (lambda t: re.sub(r"\s+", "_", t.strip()) or "unknown", lambda t: " ".join(t.split())):
        names = distinct_names(labels, rename)
        assert len(set(names.values())) == len(labels)
        for label in labels:  # a label the format keeps keeps its name; a renamed one starts so
            assert names[label] == label if rename(label) == label else names[label].startswith(rename(label))


def test_a_space_and_a_no_break_space_stay_two_planners_in_the_ompl_export(tmp_path) -> None:
    """An old results folder (before NBSP was refused) with `a b`, `a<NBSP>b` and `a_b`."""
    import sqlite3

    from bench.report import export_ompl

    labels = ["a b", "a\u00a0b", "a_b"]
    folder = _relabelled(write_results(tmp_path / "run", planners=["aco", "rrtstar"], trials=2,
                                       world_label="w x"), labels)
    db = export_ompl(folder, "ompl-db", tmp_path / "k.db")
    conn = sqlite3.connect(db)
    names = [r[0] for r in conn.execute("SELECT name FROM plannerConfigs ORDER BY id")]
    assert len(set(names)) == 3 and "a_b" in names and "a b" in names  # changed: a b, a<NBSP>b
    assert [r[0] for r in conn.execute("SELECT name FROM experiments")] == ["w_x"]
    counts = conn.execute("SELECT plannerid, COUNT(*) FROM runs GROUP BY plannerid").fetchall()
    assert sorted(c for _, c in counts) == [2, 2, 2]


def test_a_no_break_space_label_is_refused_by_bench_run(tmp_path) -> None:
    from tests.test_hostile_plugins import PLUGINS, bench

    exp = tmp_path / "e.toml"
    exp.write_text('trials = 1\n[[planners]]\nid = "t_over"\nlabel = "a\\u00a0b"\n'
                   '[[worlds]]\nid = "test_hills"\n')
    proc = bench("--plugin", str(PLUGINS / "faulty.py"), "run", str(exp), "--quiet", cwd=tmp_path)
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "U+00A0" in lines[0], proc.stderr


def test_display_labels_stay_distinct_when_shortened() -> None:
    shown = display_labels(["a" * 50 + "1", "a" * 50 + "2", "short"], width=20)
    assert len(set(shown.values())) == 3 and all(len(v) <= 20 for v in shown.values())


def test_markdown_escaping_leaves_no_markup() -> None:
    for text in HOSTILE_PLANNERS[:7]:
        escaped = md_text(text)
        assert re.search(r"(?<!\\)[<>&`*\[\]$|]", escaped) is None, escaped
    assert md_text("aco_pso") == "aco_pso"  # intraword underscores are not emphasis


# -- the report --------------------------------------------------------------------------------------
def _world(folder: Path, seed: int) -> Path:
    """Give the folder's world parameters of its own, so that the report shows it apart."""
    trials = pd.read_parquet(folder / "runs.parquet")
    trials["world_params"] = json.dumps({"seed": seed})
    trials.to_parquet(folder / "runs.parquet", index=False)
    return folder


def _relabelled(folder: Path, labels: list[str]) -> Path:
    """A results folder whose planners carry `labels` (rows copied from the synthetic planners)."""
    trials = pd.read_parquet(folder / "runs.parquet")
    paths = pd.read_parquet(folder / "paths.parquet")
    progress = pd.read_parquet(folder / "progress.parquet")
    base = list(dict.fromkeys(trials["planner"]))
    parts: dict[str, list[pd.DataFrame]] = {"t": [], "p": [], "g": []}
    for i, label in enumerate(labels):
        src = base[i % len(base)]
        for key, frame in (("t", trials), ("p", paths), ("g", progress)):
            rows = frame[frame["planner"] == src].copy()
            rows["planner"] = label
            rows["run_key"] = rows["run_key"] + f"-{i}"
            if key == "t":  # a configuration of its own, so that the report keeps the label
                rows["planner_params"] = json.dumps({"variant": i})
            parts[key].append(rows)
    pd.concat(parts["t"]).to_parquet(folder / "runs.parquet", index=False)
    pd.concat(parts["p"]).to_parquet(folder / "paths.parquet", index=False)
    pd.concat(parts["g"]).to_parquet(folder / "progress.parquet", index=False)
    (folder / "trials.jsonl").unlink()  # the tables are the truth here
    return folder


class _Tags(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, list[tuple[str, str | None]]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, attrs))

    def handle_data(self, data):
        self.text.append(data)


def _png_size(path: Path) -> tuple[int, int]:
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return width, height


@pytest.fixture(scope="module")
def hostile_report(tmp_path_factory) -> tuple[Path, Path, float]:
    root = tmp_path_factory.mktemp("hostile")
    main = _relabelled(write_results(root / "runs" / "a", planners=["aco", "rrtstar"], trials=3,
                                     world_label="../../x"), HOSTILE_PLANNERS)
    others = [_world(write_results(root / "runs" / name, planners=["aco"], trials=2, world_label=label,
                                   root_seed=i), i + 2) for i, (name, label) in
              enumerate((("b", "tiny.v1"), ("c", "tiny.v2")))]  # they shared table2_tiny.*
    t0 = time.perf_counter()
    build_report([main, *others], root / "out" / "report")
    return root, root / "out" / "report", time.perf_counter() - t0


def test_hostile_labels_write_no_file_outside_the_report(hostile_report) -> None:
    root, out, seconds = hostile_report
    outside = [p for p in root.rglob("*") if p.is_file() and out not in p.parents
               and root / "runs" not in p.parents]
    assert outside == []
    assert seconds < 60  # a 20,000-character label took 118 s and 4.4 GB
    stems = sorted(p.name for p in (out / "tables").glob("table2_*.csv"))
    assert len(stems) == 3 and all(STEM.fullmatch(s[len("table2_"):-4]) for s in stems)


def test_figures_stay_small_and_do_not_parse_mathtext(hostile_report) -> None:
    _, out, _ = hostile_report
    pngs = sorted((out / "figures").glob("*.png"))
    assert len(pngs) >= 3 * 5
    for png in pngs:
        width, height = _png_size(png)
        assert width < 3000 and height < 3000, (png.name, width, height)


def test_html_has_no_injected_markup_and_shows_labels_verbatim(hostile_report) -> None:
    _, out, _ = hostile_report
    page = (out / "report.html").read_text(encoding="utf-8")
    parser = _Tags()
    parser.feed(page)
    # the only images are the report's own plan views, inlined as data (no label can add one)
    images = [dict(attrs) for t, attrs in parser.tags if t == "img"]
    assert all((a.get("src") or "").startswith("data:image/png;base64,") for a in images)
    assert len(images) == 3  # one plan view per world
    assert not [(t, a) for t, attrs in parser.tags for a, _ in attrs if a.startswith("on")]
    text = "".join(parser.text)
    for label in HOSTILE_PLANNERS[:7]:
        assert label in text, label[:40]


def test_markdown_escapes_every_label(hostile_report) -> None:
    _, out, _ = hostile_report
    md = (out / "report.md").read_text(encoding="utf-8")
    assert re.search(r"(?<!\\)[<>&$]", md) is None  # no HTML, entity or math from data
    assert md_text("<img src=x onerror=alert(1)>") in md and md_text("a&b_%{}") in md
    for image in re.findall(r"\]\(([^)]*)\)", md):
        assert (out / image).is_file() and ".." not in image


_LATEX_MACROS = ("\\textbackslash{}", "\\textasciitilde{}", "\\textasciicircum{}", "\\textless{}",
                 "\\textgreater{}")


def _latex_clean(cell: str) -> bool:
    """True when `cell` has no LaTeX special character that is not escaped."""
    for macro in _LATEX_MACROS:
        cell = cell.replace(macro, "")
    cell = re.sub(r"\\[&%$#_{}]", "", cell)
    return re.search(r"[&%$#_{}~^\\]", cell) is None


def test_latex_escapes_every_special_character(hostile_report) -> None:
    _, out, _ = hostile_report
    for tex in (out / "tables").glob("*.tex"):
        body = tex.read_text(encoding="utf-8")
        caption = re.search(r"\\caption\{(.*)\}$", body, re.M).group(1)
        assert _latex_clean(caption), caption
        rows = body.split("\\toprule")[1].split("\\bottomrule")[0].replace("\\midrule", "")
        for line in filter(None, (x.strip() for x in rows.splitlines())):
            assert line.endswith(" \\\\"), line[:80]
            for cell in re.split(r"(?<!\\)&", line[:-3]):
                assert _latex_clean(cell), (tex.name, cell[:80])
    summary = (out / "tables" / "summary.tex").read_text(encoding="utf-8")
    assert r"a\&b\_\%\{\}" in summary and r"\$\textbackslash{}undefinedcmd\{x\}\$" in summary
    assert r"\#1 \textasciitilde{}\textasciicircum{}\textbackslash{}" in summary
