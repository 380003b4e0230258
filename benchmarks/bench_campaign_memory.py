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
    python benchmarks/bench_campaign_memory.py --tables-only [--small 10000] [--trials 100000]

The full measurement takes about 80 minutes at 10^5 trials on a 2-core machine (every planning
run forks a process per smoothed row). `--tables-only` measures the part of the parent that
depends on the number of trials once the campaign loop is flat: it runs a heavy campaign of
`--seed-runs` planning runs, copies its journal records (new run keys and trial numbers) into
journals of `--small` and `--trials` rows, and measures how much writing the tables of each grows
a fresh process (`storage.write_tables`, after a warm-up on one record).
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


TABLES = """
import resource, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from bench import storage
storage.write_tables(Path({warm!r}))  # imports and first-use allocations out of the measurement
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
n = storage.write_tables(Path({run!r}))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"ran": n, "grown_mb": (peak - base) / 1024.0, "peak_rss_mb": peak / 1024.0}}))
"""


def measure_tables(small: int, trials: int, seed_runs: int, jobs: int) -> dict:
    """Table-writing growth on copies of a real heavy campaign's records (see the docstring)."""
    plugins = [str(ROOT / "tests" / "plugins" / "faulty.py"), str(ROOT / "tests" / "plugins" / "slow.py")]
    with tempfile.TemporaryDirectory(prefix="seabench-memory-") as tmp:
        tmp_path = Path(tmp)
        code = CHILD.format(root=str(ROOT), plugins=plugins, trials=3 * seed_runs, jobs=jobs, results=tmp)
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"campaign failed: {done.stderr[-2000:]}")
        (source,) = tmp_path.glob("*/trials.jsonl")
        records = [json.loads(line) for line in source.read_text().splitlines()]
        out = {}
        for label, n in (("warm", 1), ("small", small), ("large", trials)):
            run = tmp_path / label
            run.mkdir()
            (run / "schema.json").write_bytes((source.parent / "schema.json").read_bytes())
            with open(run / "trials.jsonl", "w") as fh:
                for i in range(n):
                    record = records[i % len(records)]
                    record["row"]["run_key"] = f"{i * 2654435761 % 2**64:016x}"
                    record["row"]["trial"] = i // 3 + 1
                    fh.write(json.dumps(record) + "\n")
            if label != "warm":
                code = "import json\n" + TABLES.format(root=str(ROOT), warm=str(tmp_path / "warm"), run=str(run))
                done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
                if done.returncode != 0:
                    raise SystemExit(f"write_tables failed: {done.stderr[-2000:]}")
                out[label] = json.loads(done.stdout.strip().splitlines()[-1])
        return out


def main_tables(args: argparse.Namespace) -> None:
    got = measure_tables(args.small, args.trials, args.seed_runs, args.jobs)
    small, large = got["small"], got["large"]
    per_1000 = (large["grown_mb"] - small["grown_mb"]) / ((large["ran"] - small["ran"]) / 1000.0)
    out = {"small_trials": small["ran"], "trials": large["ran"],
           "tables_growth_mb_small": round(small["grown_mb"], 1), "tables_growth_mb": round(large["grown_mb"], 1),
           "tables_growth_mb_per_1000_trials": round(per_1000, 3),
           "target_growth_mb_per_1000": TARGET_GROWTH_MB_PER_1000}
    if args.json:
        print(json.dumps(out))
        return
    ok = per_1000 < TARGET_GROWTH_MB_PER_1000
    print(f"writing the tables grows the parent by {out['tables_growth_mb_small']:.1f} MB at "
          f"{out['small_trials']:,} trials and {out['tables_growth_mb']:.1f} MB at {out['trials']:,}: "
          f"{per_1000:.3f} MB per 1,000 trials (target < {TARGET_GROWTH_MB_PER_1000:g}) {'ok' if ok else 'MISSED'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", type=int, default=10_000)
    parser.add_argument("--trials", type=int, default=100_000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--tables-only", action="store_true",
                        help="measure the tables' growth on copies of a heavy campaign's records")
    parser.add_argument("--seed-runs", type=int, default=300, help="planning runs of that campaign")
    args = parser.parse_args()
    if args.tables_only:
        main_tables(args)
        return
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
