"""Peak memory of the campaign's parent process over a long, heavy campaign of fast trials.

The parent only schedules trials, enforces limits and appends records the workers encoded, and
the tables are streamed from the journal at the end, so its memory must not grow with the
number of trials. The campaign runs in a child Python process, which reports its own peak RSS
(`ru_maxrss` of RUSAGE_SELF: the parent alone, not its workers). The campaign is heavy: a
fast planner crossed with two smoothers (so every planning run records three rows, each in a
process of its own), every metric, and the reference optimum. Targets: growth under 1 MB per
1,000 trials between the small and the large campaign (default 10^4 and 10^5 trials), and a
peak under 600 MB.

    python benchmarks/bench_campaign_memory.py [--small 10000] [--trials 100000] [--jobs 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_MB = 600.0
TARGET_GROWTH_MB_PER_1000 = 1.0

CHILD = """
import json, resource, sys, time
sys.path.insert(0, {root!r})
from bench.experiment import Entry, Experiment
from bench.harness import run_campaign
from bench.plugins import load_registry

registry = load_registry({plugins!r})
runs = -(-{trials} // 3)  # three rows per planning run: the planner's own and two smoothers'
exp = Experiment(name="memory", planners=(Entry("t_instant"),), worlds=(Entry("test_hills"),),
                 trials=runs, time_limit=5.0, jobs={jobs}, reference="lattice_optimum",
                 smoothers=(Entry("none"), Entry("shortcut"), Entry("turns")), metrics=None)
t0 = time.perf_counter()
from pathlib import Path
outcome = run_campaign(exp, registry, results_root=Path({results!r}))
wall = time.perf_counter() - t0
peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"ran": outcome.ran, "wall_s": wall, "peak_rss_mb": peak_kb / 1024.0}}))
"""


def measure(trials: int, jobs: int) -> dict:
    plugins = [str(ROOT / "tests" / "plugins" / "faulty.py"), str(ROOT / "tests" / "plugins" / "slow.py")]
    with tempfile.TemporaryDirectory(prefix="seabench-memory-") as results:
        code = CHILD.format(root=str(ROOT), plugins=plugins, trials=trials, jobs=jobs, results=results)
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"campaign failed: {done.stderr[-2000:]}")
        return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", type=int, default=10_000)
    parser.add_argument("--trials", type=int, default=100_000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    small = measure(min(args.small, args.trials), args.jobs)
    big = measure(args.trials, args.jobs)
    growth = big["peak_rss_mb"] - small["peak_rss_mb"]
    per_1000 = growth / max((big["ran"] - small["ran"]) / 1000.0, 1e-9)
    out = {
        "trials": big["ran"],
        "small_trials": small["ran"],
        "parent_peak_rss_mb": round(big["peak_rss_mb"], 1),
        "parent_peak_rss_mb_small": round(small["peak_rss_mb"], 1),
        "growth_mb": round(growth, 1),
        "growth_mb_per_1000_trials": round(per_1000, 3),
        "campaign_wall_s": round(big["wall_s"], 1),
        "small_campaign_wall_s": round(small["wall_s"], 1),
        "target_mb": TARGET_MB,
        "target_growth_mb_per_1000": TARGET_GROWTH_MB_PER_1000,
        "benchmark_wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.json:
        print(json.dumps(out))
        return
    ok = out["parent_peak_rss_mb"] < TARGET_MB and per_1000 < TARGET_GROWTH_MB_PER_1000
    print(f"parent peak RSS: {out['small_trials']:,} trials {out['parent_peak_rss_mb_small']:.0f} MB, "
          f"{out['trials']:,} trials {out['parent_peak_rss_mb']:.0f} MB (target < {TARGET_MB:.0f} MB)")
    print(f"growth {out['growth_mb']:.1f} MB = {per_1000:.3f} MB per 1,000 trials "
          f"(target < {TARGET_GROWTH_MB_PER_1000:g}) {'ok' if ok else 'MISSED'}; "
          f"campaigns {out['small_campaign_wall_s']:.0f} s and {out['campaign_wall_s']:.0f} s")


if __name__ == "__main__":
    main()
