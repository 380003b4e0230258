"""Hostile paths: outputs aimed at a results folder's own files, at a folder, at a link, at a
path that cannot be made; input files nested too deeply; a malformed scheduler address. Each is
one line on stderr and exit code 2, nothing is overwritten, and no results folder is left behind.
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from bench import storage
from bench.errors import UsageError
from bench.report.synthetic import suite_trials, write_results

ROOT = Path(__file__).resolve().parents[1]
FAULTY = ROOT / "tests" / "plugins" / "faulty.py"


def bench(*args: str, cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})


def in_process(*args: str, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
               ) -> subprocess.CompletedProcess:
    """`bench ARGS` through the CLI's own entry point, in this process (no start-up cost)."""
    from bench import cli

    capsys.readouterr()
    monkeypatch.setattr(sys, "argv", ["bench", *args])
    try:
        cli.main()
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, captured.out, captured.err)


def _one_line(proc: subprocess.CompletedProcess, *words: str) -> str:
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr and all(w in lines[0] for w in words), lines[0]
    return lines[0]


def _contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_results(tmp_path_factory.mktemp("run") / "20240501-120000-paper", trials=3)


# -- outputs -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [
    ["export", "--format", "ompl-log", "-o", "{run}/trials.jsonl"],
    ["export", "--format", "ompl-log", "-o", "{run}/runs.parquet"],
    ["export", "--format", "ompl-log", "-o", "{run}/config.json"],
    ["export", "--format", "ompl-db", "-o", "{run}/manifest.json"],
    ["export", "--format", "ompl-log", "-o", "{link}/runs.csv"],  # through a link to the folder
    ["export", "--format", "ompl-log", "-o", "{run}/worlds/paper.npz"],
    ["report", "-o", "{run}/trials.jsonl"],
    ["report", "-o", "{run}/worlds"],
])
def test_an_output_over_a_results_folders_own_files_is_refused(run_dir, tmp_path, args, capsys,
                                                               monkeypatch) -> None:
    """`bench export RUN -o RUN/trials.jsonl` overwrote the run's own journal: all results gone."""
    link = tmp_path / "link"
    link.symlink_to(run_dir, target_is_directory=True)
    before = _contents(run_dir)
    command, *rest = args
    rest = [a.format(run=run_dir, link=link) for a in rest]
    _one_line(in_process(command, str(run_dir), *rest, capsys=capsys, monkeypatch=monkeypatch),
              "own", "nothing was written")
    assert _contents(run_dir) == before


def test_export_to_a_folder_and_report_to_a_file_are_one_line(run_dir, tmp_path, capsys, monkeypatch) -> None:
    def cli(*args: str) -> subprocess.CompletedProcess:
        return in_process(*args, capsys=capsys, monkeypatch=monkeypatch)

    _one_line(cli("export", str(run_dir), "-o", "/"), "is a folder")
    existing = tmp_path / "existing-file"
    existing.write_text("mine")
    _one_line(cli("report", str(run_dir), "-o", str(existing)), "is a file")
    assert existing.read_text() == "mine"
    _one_line(cli("export", str(run_dir), "-o", "/dev/null/x/k.log"), "/dev/null/x")
    _one_line(bench("export", str(run_dir), "-o", "/", cwd=tmp_path), "is a folder")  # and as a user sees it


def test_an_export_replaces_a_link_instead_of_writing_through_it(run_dir, tmp_path) -> None:
    target = tmp_path / "someone-elses.log"
    target.write_text("keep me")
    out = tmp_path / "benchmark.log"
    out.symlink_to(target)
    from bench.report import export_ompl

    export_ompl(run_dir, "ompl-log", out)
    assert target.read_text() == "keep me"
    assert not out.is_symlink() and out.read_text().startswith("seabench version")
    assert not list(tmp_path.glob("*.tmp"))


def test_a_failed_database_export_keeps_the_old_database_whole(run_dir, tmp_path, monkeypatch) -> None:
    """The old database was unlinked before the new one was made: a kill in between left a
    torn file, or none. Now it is replaced in one rename, after the new one is complete."""
    stats = pytest.importorskip("ompl._benchmark_statistics")
    from bench.report import export_ompl

    db = tmp_path / "k.db"
    export_ompl(run_dir, "ompl-db", db)
    old = db.read_bytes()
    real = stats.readBenchmarkLog

    def killed_half_way(path: str, files: list[str], moveitformat: bool) -> None:
        real(path, files[:1], moveitformat)
        raise KeyboardInterrupt  # as a kill -9 would stop it, mid-way

    monkeypatch.setattr(stats, "readBenchmarkLog", killed_half_way)
    with pytest.raises(KeyboardInterrupt):
        export_ompl(run_dir, "ompl-db", db)
    assert db.read_bytes() == old and sorted(p.name for p in tmp_path.iterdir()) == ["k.db"]
    with sqlite3.connect(db) as conn:
        assert conn.execute("SELECT count(*) FROM runs").fetchone()[0] == 12  # 4 planners x 3


def test_a_failed_ioh_export_keeps_the_earlier_export_whole(tmp_path, monkeypatch) -> None:
    from bench.report import ioh

    trials = suite_trials([("a-001", "easy", 10000.0), ("b-002", "hard", 20000.0)], trials=2, seed=1)
    out = ioh.export_ioh(trials, tmp_path / "ioh")
    before = _contents(out)

    def boom(*args, **kwargs):
        raise RuntimeError("killed mid-export")

    monkeypatch.setattr(ioh, "json", SimpleNamespace(dumps=boom))  # after the first .dat file
    with pytest.raises(RuntimeError):
        ioh.export_ioh(trials, out)
    assert _contents(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["ioh"]
    monkeypatch.undo()
    with pytest.raises(UsageError, match="own logs"):
        ioh.export_ioh(trials, write_results(tmp_path / "run", trials=1) / "logs")


def test_a_report_never_writes_through_a_link_in_its_folder(tmp_path) -> None:
    from bench.report import build_report

    run = write_results(tmp_path / "run", planners=["aco", "aco_pso"], trials=2)
    outside = tmp_path / "outside"
    outside.mkdir()
    (run / "figures").symlink_to(outside, target_is_directory=True)
    with pytest.raises(storage.LinkRefused, match="figures is a symbolic link"):
        build_report([run])
    assert not list(outside.iterdir())


# -- where runs go, and what they read ---------------------------------------------------------------------------
def _run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    return bench("--plugin", str(FAULTY), "run", "--planners", "t_over", "--world", "test_hills",
                 "--trials", "1", "--quiet", *args, cwd=tmp_path, timeout=120)


def test_a_results_dir_that_cannot_be_made_is_one_line(tmp_path) -> None:
    _one_line(_run(tmp_path, "--results-dir", "/dev/null/x"), "cannot make a results folder in /dev/null/x")


def test_a_read_only_results_dir_is_one_line(tmp_path) -> None:
    mount = tmp_path / "ro"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(mount)],
                          capture_output=True, text=True, timeout=10)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root / CAP_SYS_ADMIN): {done.stderr.strip()}")
    try:
        _one_line(_run(tmp_path, "--results-dir", str(mount / "results")), "Read-only file system")
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, timeout=10)


def test_an_experiment_nested_5000_deep_is_one_line(tmp_path) -> None:
    from bench.errors import ConfigError
    from bench.experiment import MAX_NESTING, load_experiment

    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    proc = bench("run", str(deep), "--results-dir", str(tmp_path / "r"), "--quiet", cwd=tmp_path)
    _one_line(proc, "nested too deeply")
    assert not (tmp_path / "r").exists()
    nested = tmp_path / "nested.toml"  # parses, but no experiment nests 40 deep
    nested.write_text('planners = [{id = "astar", params = {p = ' + "[" * 40 + "]" * 40 + "}}]\n")
    with pytest.raises(ConfigError, match=f"nested 44 deep; an experiment needs at most {MAX_NESTING}"):
        load_experiment(nested)


def test_a_malformed_scheduler_address_is_refused_before_any_folder(tmp_path) -> None:
    pytest.importorskip("distributed")
    from bench.dask_executor import check_scheduler
    from bench.errors import ConfigError

    proc = _run(tmp_path, "--executor", "dask", "--scheduler", "tcp://not a url", "--results-dir", str(tmp_path / "r"))
    _one_line(proc, "is not a Dask address")
    assert not (tmp_path / "r").exists()
    for address in ("tcp://host:notaport", "tcp://h:99999", "tcp://:8786", "foo://bar", "tcp://a::b"):
        with pytest.raises(ConfigError, match="is not a Dask address"):
            check_scheduler(address)
    for address in ("tcp://10.0.0.1:8786", "tls://scheduler:8786", "tcp://[::1]:8786", "inproc://x"):
        check_scheduler(address)
