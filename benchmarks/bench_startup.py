"""Start-up cost of the `bench` command: what every CLI call (and every CLI test) pays.

Measures, each in fresh interpreters (median of --repeats): the import of `bench.cli` as
`python -X importtime` reports it (target < 0.3 s), and the wall time of `bench --help` and
`bench list`; and checks that `bench --help` and `bench list` import neither pandas, trimesh nor
OMPL (they only need the registry and the parameter declarations); and how soon `bench run`,
in a terminal (a pseudo-terminal), prints its first output (target < 2 s): the set-up phases
are named as they run, so a first run that compiles kernels is never silent.

    python benchmarks/bench_startup.py [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_IMPORT_S = 0.3
TARGET_FIRST_OUTPUT_S = 2.0
HEAVY = ("pandas", "trimesh", "ompl")
PROBE = """
import sys
sys.argv = ["bench", *{args!r}]
import bench.cli
try:
    bench.cli.main()
except SystemExit:
    pass
print("HEAVY=" + ",".join(m for m in {heavy!r} if m in sys.modules), file=sys.stderr)
"""


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "200"}


def import_seconds() -> float:
    """Cumulative import time of bench.cli (microseconds in -X importtime's last column)."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", "import bench.cli"],
                          capture_output=True, text=True, env=env(), check=True)
    for line in reversed(done.stderr.splitlines()):
        if line.rstrip().endswith(" bench.cli"):
            return int(line.split("|")[1]) / 1e6
    raise RuntimeError("bench.cli not in the import-time report")


def command(args: list[str]) -> tuple[float, list[str]]:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", PROBE.format(args=args, heavy=HEAVY)],
                          capture_output=True, text=True, env=env())
    wall = time.perf_counter() - t0
    heavy = next(line for line in done.stderr.splitlines() if line.startswith("HEAVY="))
    return wall, [m for m in heavy.removeprefix("HEAVY=").split(",") if m]


def first_output(args: list[str]) -> float:
    """Seconds until `bench ARGS`, in a pseudo-terminal, prints anything."""
    import pty
    import select
    import tempfile

    with tempfile.TemporaryDirectory() as results:
        t0 = time.perf_counter()
        pid, fd = pty.fork()
        if pid == 0:  # the child
            os.execve(sys.executable, [sys.executable, "-m", "bench.cli", *args, "--results-dir", results], env())
        first = float("inf")
        while True:
            ready, _, _ = select.select([fd], [], [], 1.0)
            if ready:
                try:
                    chunk = os.read(fd, 65536)
                except OSError:
                    break
                if not chunk:
                    break
                first = min(first, time.perf_counter() - t0)
        os.waitpid(pid, 0)
    return first


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    imports = [import_seconds() for _ in range(args.repeats)]
    helps = [command(["--help"]) for _ in range(args.repeats)]
    lists = [command(["list"]) for _ in range(args.repeats)]
    firsts = [first_output(["run", "--planners", "aco_pso", "--trials", "1"]) for _ in range(args.repeats)]
    out = {
        "import_bench_cli_s": round(statistics.median(imports), 3),
        "bench_help_wall_s": round(statistics.median(w for w, _ in helps), 3),
        "bench_list_wall_s": round(statistics.median(w for w, _ in lists), 3),
        "heavy_modules_help": sorted({m for _, ms in helps for m in ms}),
        "heavy_modules_list": sorted({m for _, ms in lists for m in ms}),
        "target_import_s": TARGET_IMPORT_S,
        "bench_run_first_output_s": round(statistics.median(firsts), 3),
        "target_first_output_s": TARGET_FIRST_OUTPUT_S,
    }
    if args.json:
        print(json.dumps(out))
        return
    ok = "ok" if out["import_bench_cli_s"] < TARGET_IMPORT_S else "MISSED"
    print(f"import bench.cli (median of {args.repeats}): {out['import_bench_cli_s']:.3f} s "
          f"(target < {TARGET_IMPORT_S} s) {ok}")
    print(f"bench --help: {out['bench_help_wall_s']:.2f} s wall; heavy modules: "
          f"{out['heavy_modules_help'] or 'none'} (target: none)")
    print(f"bench list:   {out['bench_list_wall_s']:.2f} s wall; heavy modules: "
          f"{out['heavy_modules_list'] or 'none'} (target: none)")
    first_ok = "ok" if out["bench_run_first_output_s"] < TARGET_FIRST_OUTPUT_S else "MISSED"
    print(f"bench run, first output in a terminal: {out['bench_run_first_output_s']:.2f} s "
          f"(target < {TARGET_FIRST_OUTPUT_S:g} s) {first_ok}")


if __name__ == "__main__":
    main()
