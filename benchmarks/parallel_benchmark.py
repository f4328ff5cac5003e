"""The main job's wall time on one process against `--jobs N` worker processes, each run a
fresh `maskdp-zoo benchmark --small` command as a user types it, alternating, and whether the
two wrote the same results.

    python benchmarks/parallel_benchmark.py [--jobs 2] [--rounds 2] [--domain ...]

Prints each run's wall seconds, the median of each side, their ratio (one process over N),
and `same_results`: whether every score and entry of the two `benchmark.json` files agrees
(their timing fields aside). Run it with nothing else on the machine: a job on another core
takes that core from the workers.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def without_timings(x):
    if isinstance(x, dict):
        return {k: without_timings(v) for k, v in x.items() if k != "seconds"}
    return [without_timings(v) for v in x] if isinstance(x, list) else x


def run(jobs: int, domains: list[str], out: Path) -> float:
    command = ["maskdp-zoo", "benchmark", "--small", "--no-plots", "--jobs", str(jobs), "--out", str(out)]
    command += ["--domain", *domains] if domains else []
    t0 = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--rounds", type=int, default=2, help="runs of each side, alternating")
    p.add_argument("--domain", nargs="+", default=[], help="default: the benchmark's own (every zoo domain)")
    args = p.parse_args()
    if shutil.which("maskdp-zoo") is None:
        sys.exit("maskdp-zoo is not on PATH: install the package first (see the README)")
    tmp = Path(tempfile.mkdtemp())
    load = os.getloadavg()[0]
    seconds = {1: [], args.jobs: []}
    for r in range(args.rounds):
        for jobs in (1, args.jobs) if r % 2 == 0 else (args.jobs, 1):
            seconds[jobs].append(round(run(jobs, args.domain, tmp / f"jobs{jobs}"), 2))
    results = [json.loads((tmp / f"jobs{j}" / "benchmark.json").read_text()) for j in (1, args.jobs)]
    one, many = (statistics.median(seconds[j]) for j in (1, args.jobs))
    command = "maskdp-zoo benchmark --small" + (f" --domain {' '.join(args.domain)}" if args.domain else "")
    print(
        json.dumps(
            {
                "command": command,
                "cpus": os.cpu_count(),
                "load_before": round(load, 2),
                "seconds_one_process": seconds[1],
                f"seconds_{args.jobs}_jobs": seconds[args.jobs],
                f"ratio_one_process_over_{args.jobs}_jobs": round(one / many, 3),
                "same_results": without_timings(results[0]) == without_timings(results[1]),
            },
            indent=2,
        )
    )
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
