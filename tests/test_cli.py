"""The command line as a user meets it: real subprocesses, real exit codes, real output."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
FAULTY = ROOT / "tests" / "plugins" / "faulty.py"


def bench(*args: str, cwd: Path, env: dict | None = None, timeout: float = 240) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True,
        timeout=timeout, env=full_env,
    )


def _one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    return lines[0]


def test_run_prints_table2_and_results_line(tmp_path):
    proc = bench("--plugin", str(FAULTY), "run", "--planners", "t_over,t_random", "--world", "test_hills",
                 "--trials", "3", "--time-limit", "1", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for header in ("1 time", "2 times", "3 times", "Average", "success", "median", "gap"):
        assert header in out
    last = out.strip().splitlines()[-1]
    assert last.startswith("Results: ")
    run_dir = tmp_path / last.removeprefix("Results: ").strip()
    trials = pd.read_parquet(run_dir / "runs.parquet")
    assert len(trials) == 6 and trials.success.all()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--planners", "rrtstr"], "did you mean 'rrtstar'"),
        (["run", "--planners", "aco", "--world", "papr"], "did you mean 'paper'"),
        (["run", "--planners", "aco", "--trials", "0"], "trials must be >= 1"),
        (["run", "--planners", "aco", "--time-limit", "-3"], "time limit must be > 0"),
        (["run", "--planners", "aco", "--world-param", "start=1000,10000,-50"], "start"),
        (["run", "--planners", "aco", "--world-param", "start=abc"], "start must be x,y,z"),
        (["run", "--planners", "aco", "--world-param", "nonsense=1"], "no parameter 'nonsense'"),
        (["run", "--planners", "aco", "--world-param", "oops"], "KEY=VALUE"),
        (["run", "missing.toml"], "experiment file not found"),
        (["--plugin", "nope.py", "list"], "plugin file not found"),
        (["report", "no-such-dir"], "no-such-dir"),
        (["run", "--planner", "aco"], "No such option: --planner"),
        (["rn"], "No such command 'rn'"),
        (["run", "--trials", "six"], "Invalid value for '--trials'"),
        (["run", "--jobs", "1.5"], "Invalid value for '--jobs'"),
        (["world", "show"], "Missing argument"),
        (["run", "--planners", "RRTstar"], "did you mean 'rrtstar'"),
        (["run", "--planners", "aco", "--vehicle", "max_pitch_deg=95"], "max_pitch_deg must be"),
        (["run", "--planners", "aco", "--vehicle", "safty_radius=5"], "did you mean 'safety_radius'"),
        (["run", "--planners", "aco", "--clock", "sundial"], "clock must be one of"),
        (["run", "--planners", "aco", "--time-limit", "inf"], "time limit must be"),
        (["run", "--planners", "aco", "--time-limit", "1e308"], "time limit must be"),
        (["run", "--planners", "aco", "--max-iterations", "0"], "max iterations must be"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, args, needle):
    line = _one_line_error(bench(*args, cwd=tmp_path))
    assert needle in line


def test_start_inside_seabed_is_user_error(tmp_path):
    line = _one_line_error(
        bench("--plugin", str(FAULTY), "run", "--planners", "t_over", "--world", "test_hills",
              "--world-param", "start=5000,4000,300", cwd=tmp_path)
    )
    assert "collides with the seabed" in line


def test_malformed_experiment_file(tmp_path):
    (tmp_path / "bad.toml").write_text("trials = [\n")
    assert "not valid TOML" in _one_line_error(bench("run", "bad.toml", cwd=tmp_path))
    (tmp_path / "bad2.toml").write_text('planners = ["aco"]\ntrails = 3\n')
    assert "unknown experiment key 'trails'" in _one_line_error(bench("run", "bad2.toml", cwd=tmp_path))


def test_experiment_file_with_cli_override(tmp_path):
    (tmp_path / "exp.toml").write_text(
        'name = "mine"\ntrials = 5\ntime_limit = 1.0\n'
        '[[planners]]\nid = "t_over"\n[[planners]]\nid = "t_random"\nlabel = "rand"\n'
        '[[worlds]]\nid = "test_hills"\nparams = { seed = 3 }\n'
    )
    proc = bench("--plugin", str(FAULTY), "run", "exp.toml", "--trials", "2", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run_dir = tmp_path / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    assert run_dir.name.endswith("-mine")
    trials = pd.read_parquet(run_dir / "runs.parquet")
    assert sorted(trials.planner.unique()) == ["rand", "t_over"] and trials.trial.max() == 2
    assert json.loads(trials.world_params.iloc[0])["seed"] == 3


def test_list_shows_builtins_with_sources_and_params(tmp_path):
    proc = bench("list", cwd=tmp_path, env={"COLUMNS": "250"})
    assert proc.returncode == 0, proc.stderr
    for name in ("aco", "aco_pso", "rrtstar", "lattice_optimum", "paper", "grid", "length", "clearance"):
        assert name in proc.stdout
    assert "planners.ompl_planners" in proc.stdout and "n_ants=10" in proc.stdout
    for title in ("Planners", "Worlds", "Metrics", "Currents", "Costs", "Smoothers"):  # every kind
        assert f"\n{title}" in proc.stdout or proc.stdout.startswith(title), title
    for row in (r"│ uniform +│ currents +│ the same current everywhere +│ u=0.5, v=0.0, w=0.0",
                r"│ energy +│ bench.cost +│ .+│ speed='nominal', substep_m=None",
                r"│ shortcut +│ smoothers.builtin +│ .+│ iterations=100"):
        assert re.search(row, proc.stdout), row


def test_world_show_and_export(tmp_path):
    proc = bench("world", "show", "paper", "--world-param", "seed=2", "--export", "seabed.stl",
                 cwd=tmp_path, env={"COLUMNS": "200"})
    assert proc.returncode == 0, proc.stderr
    assert "free_node_fraction" in proc.stdout and "straight_line_m" in proc.stdout
    import trimesh

    mesh = trimesh.load(tmp_path / "seabed.stl", force="mesh")
    assert len(mesh.faces) > 1000
    # the same world frame (metres) as the stored paths: the paper's 22 km x 20 km box from O
    assert abs(mesh.bounds[0][:2]).max() < 1e-6
    assert abs(mesh.bounds[1][:2] - [22000.0, 20000.0]).max() < 1e-6


def test_plugin_that_raises_at_import_is_one_line(tmp_path):
    bad = tmp_path / "broken.py"
    bad.write_text("raise ValueError('boom')\n")
    line = _one_line_error(bench("--plugin", str(bad), "list", cwd=tmp_path))
    assert "broken.py" in line and "boom" in line


def test_duplicate_planner_id_is_clear(tmp_path):
    dup = tmp_path / "dup.py"
    dup.write_text(
        "from bench import hookimpl, PlannerSpec\n"
        "@hookimpl\ndef bench_register_planners():\n"
        "    return [PlannerSpec('aco', 'planners.aco:ACO')]\n"
    )
    line = _one_line_error(bench("--plugin", str(dup), "list", cwd=tmp_path))
    assert "'aco' is registered twice" in line


def test_no_ompl_noise_in_output(tmp_path):
    proc = bench("run", "--planners", "rrtstar,bitstar", "--trials", "2", "--time-limit", "0.5", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout + proc.stderr
    assert "nanobind" not in text and "Debug:" not in text and "Info:" not in text


@pytest.mark.parametrize("metrics", ["[]", '["clearance"]'])
def test_metrics_list_never_drops_path_length(tmp_path, metrics):
    """Found by the experiment-file fuzzer: `metrics = []` used to drop the length columns that
    Table 2 is made of, and the run ended in a KeyError after the trials."""
    (tmp_path / "exp.toml").write_text(
        f'trials = 2\ntime_limit = 1.0\nmetrics = {metrics}\n'
        '[[planners]]\nid = "t_over"\n[[worlds]]\nid = "test_hills"\n'
    )
    proc = bench("--plugin", str(FAULTY), "run", "exp.toml", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Average" in proc.stdout
    run_dir = tmp_path / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    trials = pd.read_parquet(run_dir / "runs.parquet")
    assert trials["length_m"].notna().all() and trials["length_km"].notna().all()
    assert ("min_clearance_m" in trials) == ("clearance" in metrics)
    assert "max_pitch_deg" not in trials


@pytest.mark.parametrize("width", [80, 120, 200])
def test_table2_fits_the_terminal_with_many_trials(tmp_path, width):
    """30 trials do not fit in 80 columns: the table shows the trials that fit, never wraps a
    cell, and keeps the Average over all trials."""
    from rich.console import Console

    from bench import cli
    from bench.report.synthetic import write_results
    from bench.report.tables import table2

    run_dir = write_results(tmp_path / "run", planners=["aco", "aco_pso"], trials=30)
    trials = pd.read_parquet(run_dir / "runs.parquet")
    console = Console(width=width, record=True, highlight=False)
    original = cli.out
    cli.out = console
    try:
        cli.print_tables(trials)
    finally:
        cli.out = original
    text = console.export_text()
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= width
    assert "…" not in text
    header = next(line for line in lines if "1 time" in line)
    shown = header.count("time")
    assert 1 <= shown <= 30
    if shown < 30:
        assert f"first {shown} of 30 trials" in text
    averages = table2(trials, "paper")["Average"]
    for planner, average in averages.items():
        row = next(line for line in lines if line.startswith(f"│ {planner} "))
        assert f"{average:.2f}" in row


def _cli_gaps(stdout: str) -> dict[str, str]:
    """planner -> the gap cell of the CLI summary table."""
    gaps: dict[str, str] = {}
    at = None
    for line in stdout.splitlines():
        cells = [c.strip() for c in line.strip("│┃").replace("┃", "│").split("│")]
        if cells[0] == "planner" and "gap" in cells:
            at, width = cells.index("gap"), len(cells)  # the summary's header
        elif at is not None and len(cells) == width and cells[0] and cells[at].endswith(("%", "-")):
            gaps[cells[0]] = cells[at].replace(" ", "")
    return gaps


@pytest.mark.parametrize("with_optimum", [False, True])
def test_cli_report_and_exports_show_one_gap(tmp_path, with_optimum):
    """The gap comes from one column; whether lattice_optimum is selected changes nothing."""
    import sqlite3

    planners = "t_over,t_random" + (",lattice_optimum" if with_optimum else "")
    proc = bench("--plugin", str(FAULTY), "run", "--planners", planners, "--world", "test_hills",
                 "--trials", "3", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run_dir = tmp_path / proc.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    cli = _cli_gaps(proc.stdout)
    assert set(cli) == set(planners.split(",")) and all(v != "-" for v in cli.values()), proc.stdout
    assert bench("--plugin", str(FAULTY), "report", str(run_dir), cwd=tmp_path).returncode == 0
    md = (run_dir / "report.md").read_text()
    for planner, gap in cli.items():
        row = next(line for line in md.splitlines() if line.startswith(f"| test_hills | {planner} |"))
        assert gap.replace("%", "") + " %" in row
    db = tmp_path / "arena.db"
    assert bench("--plugin", str(FAULTY), "export", str(run_dir), "--format", "ompl-db", "-o", str(db),
                 cwd=tmp_path).returncode == 0
    with sqlite3.connect(db) as con:
        rows = con.execute(
            "SELECT plannerConfigs.name, AVG(runs.gap_to_optimum) FROM runs JOIN plannerConfigs "
            "ON runs.plannerid = plannerConfigs.id WHERE runs.solved = 1 GROUP BY plannerConfigs.name"
        ).fetchall()
    exported = {name: f"{100 * g:.2f}%" for name, g in rows}
    for planner, gap in cli.items():
        assert exported[planner] == gap, (exported, cli)
    if with_optimum:
        assert cli["lattice_optimum"] == "0.00%"


def test_all_failed_run_has_the_dtypes_of_a_successful_run(tmp_path):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
    ok = bench("--plugin", str(FAULTY), "run", "--planners", "t_over", "--world", "test_hills",
               "--trials", "2", "--quiet", cwd=tmp_path / "a")
    bad = bench("--plugin", str(FAULTY), "run", "--planners", "t_raises", "--world", "test_hills",
                "--trials", "2", "--quiet", cwd=tmp_path / "b")
    assert ok.returncode == 0 and bad.returncode == 0, ok.stderr + bad.stderr
    import pyarrow.parquet as pq

    dirs = [tmp_path / d / p.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
            for d, p in (("a", ok), ("b", bad))]
    schemas = [pq.read_schema(d / "runs.parquet") for d in dirs]
    assert schemas[0].equals(schemas[1], check_metadata=False)
    frames = [pd.read_parquet(d / "runs.parquet") for d in dirs]
    assert frames[0].success.all() and not frames[1].success.any()
    assert (frames[0].dtypes == frames[1].dtypes).all()


def test_resume_of_a_finished_run_says_there_was_nothing_to_do(tmp_path):
    args = ("--plugin", str(FAULTY), "run", "--planners", "t_over", "--world", "test_hills", "--trials", "2", "--quiet")
    first = bench(*args, cwd=tmp_path)
    run_dir = first.stdout.strip().splitlines()[-1].removeprefix("Results: ").strip()
    again = bench("--plugin", str(FAULTY), "run", "--resume", run_dir, "--quiet", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "Nothing to resume: all 2 trials" in again.stdout and "Results: " in again.stdout


def test_help_and_list_import_neither_pandas_trimesh_nor_ompl(tmp_path):
    probe = ("import sys\nsys.argv = ['bench', {args}]\nimport bench.cli\ntry:\n    bench.cli.main()\n"
             "except SystemExit:\n    pass\nprint(sorted(m for m in ('pandas', 'trimesh', 'ompl') if m in sys.modules), file=sys.stderr)")
    for args in ("'--help'", "'list'"):
        proc = subprocess.run([sys.executable, "-c", probe.format(args=args)], cwd=tmp_path, capture_output=True,
                              text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert proc.stderr.strip().splitlines()[-1] == "[]", (args, proc.stderr[-500:])


def test_results_tables_are_never_cut_on_a_narrow_console():
    """A number cut to "24.…" is a number lost: results tables print at their natural width."""
    from rich.console import Console
    from rich.table import Table

    from bench.console import print_whole

    narrow = Console(width=40, record=True, highlight=False)
    table = Table()
    for col in ("planner", "success", "mean", "median", "gap"):
        table.add_column(col, no_wrap=True)
    table.add_row("lattice_optimum_with_a_long_label", "100%", "24.3071", "24.3100", "-10.79%")
    print_whole(narrow, table)
    text = narrow.export_text()
    assert "…" not in text and "lattice_optimum_with_a_long_label" in text and "-10.79%" in text
    assert narrow.width == 40  # the console is left as it was
