"""Provenance: every input file is in the manifest (absolute path, size, sha256), and a resume
refuses a folder whose inputs changed, naming the file."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from tests.test_cli import bench
from tests.test_grid_loader import CELL, elevations


def _grid(tmp_path: Path) -> Path:
    path = tmp_path / "seabed.npy"
    np.save(path, elevations())
    return path


def _run(tmp_path: Path, grid: Path, *extra: str):
    return bench("run", "--planners", "aco_pso", "--world", "grid", "--world-param", f"path={grid}",
                 "--world-param", f"cell_size={CELL}", "--trials", "2", "--time-limit", "0.5",
                 "--results-dir", str(tmp_path / "results"), "--quiet", *extra, cwd=tmp_path)


def test_the_manifest_fingerprints_every_input_and_resume_refuses_a_changed_one(tmp_path: Path) -> None:
    grid = _grid(tmp_path)
    relative = Path("seabed.npy")  # as a user types it, relative to where bench runs
    proc = _run(tmp_path, relative)
    assert proc.returncode == 0, proc.stderr
    run_dir = next((tmp_path / "results").iterdir())
    inputs = json.loads((run_dir / "manifest.json").read_text())["inputs"]
    assert inputs == [{"path": str(grid.resolve()), "size": grid.stat().st_size,
                       "sha256": hashlib.sha256(grid.read_bytes()).hexdigest()}]

    again = bench("run", "--resume", str(run_dir), "--quiet", cwd=tmp_path)
    assert again.returncode == 0 and "Nothing to resume" in again.stdout, again.stderr

    z = elevations()
    z[3, 3] += 10.0  # one cell of the seabed, same path, same size
    np.save(grid, z)
    refused = bench("run", "--resume", str(run_dir), "--quiet", cwd=tmp_path)
    errors = [line for line in refused.stderr.splitlines() if line.startswith("error: ")]
    assert refused.returncode == 2 and len(errors) == 1, refused.stderr  # the grid's warning aside
    assert f"input file {grid.resolve()} changed" in errors[0], errors[0]


def test_every_component_parameter_that_names_a_file_is_an_input(tmp_path: Path) -> None:
    from bench.experiment import Entry, Experiment
    from bench.harness import prepare_campaign
    from bench.plugins import load_registry

    grid = _grid(tmp_path)
    exp = Experiment(planners=(Entry("aco_pso"),), worlds=(Entry("grid", {"path": str(grid), "cell_size": CELL}),),
                     trials=1, reference="none")
    campaign = prepare_campaign(exp, load_registry())
    assert [f["path"] for f in campaign.inputs()] == [str(grid.resolve())]
