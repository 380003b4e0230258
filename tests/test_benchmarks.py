"""The benchmark scripts still run: a quick pass of bench_collision.py prints every key other
tools read (issue 11), and the fast path agrees with FCL on the queries it generates. Timings
are not checked here (tests check correctness; benchmarks/ measures speed)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REQUIRED = ("segment_check_us", "point_check_us", "fcl_only_segment_check_us", "disagreements", "queries",
            "rrtstar_iterations_per_cpu_s", "empty_callback_iterations_per_cpu_s", "astar_2m_nodes_s",
            "grid_2000_prepare_s", "grid_2000_peak_rss_mb", "large_world_prepare_s", "parent_overhead_ms",
            "speedup_2_jobs_aco_pso")


def test_bench_collision_quick_prints_every_required_key() -> None:
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_collision.py"), "--quick", "--json",
                           "--grid-cells", "300"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    missing = [k for k in REQUIRED if k not in out]
    assert not missing, missing
    assert all(isinstance(out[k], float) and out[k] == out[k] for k in REQUIRED)  # numbers, no NaN
    assert out["disagreements"] == 0 and out["queries"] >= 10_000
    assert out["grid_2000_straight_path_free"] == 1.0
