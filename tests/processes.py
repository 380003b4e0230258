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
