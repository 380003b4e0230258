"""Helpers for tests that drive a real `bench run` process and inspect its workers."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = [ROOT / "tests" / "plugins" / "faulty.py", ROOT / "tests" / "plugins" / "slow.py"]


def bench_run_cmd(*args: str) -> list[str]:
    """`bench --plugin faulty.py --plugin slow.py run ARGS` as an argv list."""
    plugins = [x for p in PLUGINS for x in ("--plugin", str(p))]
    return [sys.executable, "-m", "bench.cli", *plugins, "run", *args]


def bench_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def alive(pid: int) -> bool:
    """Running or sleeping; a zombie (dead, waiting for a reaper that never comes) is not."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(stat.parent.name))
        except (OSError, ValueError):
            continue
    return out


def mounted_tmpfs(folder: Path, options: str):
    """A tmpfs mounted at `folder` with `options` (e.g. "size=1m", "nr_inodes=64"), unmounted
    afterwards: a generator for fixtures. The test is skipped where it cannot be mounted (root
    or CAP_SYS_ADMIN is needed)."""
    import subprocess

    import pytest

    folder.mkdir(parents=True, exist_ok=True)
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                              capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root / CAP_SYS_ADMIN): {done.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, timeout=10)
