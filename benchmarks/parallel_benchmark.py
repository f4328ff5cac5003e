"""One process against `--jobs N` worker processes, each side a fresh command as a user types
it, alternating, and whether the two gave the same results.

    python benchmarks/parallel_benchmark.py [--jobs 2] [--rounds 2] [--domain ...]
    python benchmarks/parallel_benchmark.py --train [--steps 300]

By default the command is the main job, `maskdp-zoo benchmark --small`, and the results
compared are its `benchmark.json` files (timing fields aside). With `--train` it is
`maskdp-zoo train-zoo` of two walker models on the mixed data (built first if missing) for
`--steps` steps, exported apart from the zoo, and the results compared are the weights.
Prints each run's wall seconds, the median of each side, their ratio (one process over N),
and `same_results`. Run it with nothing else on the machine: a job on another core takes that
core from the workers.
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

TRAINED = ("maskdp", "goal-gpt")  # the two slowest zoo models to train


def without_timings(x):
    if isinstance(x, dict):
        return {k: without_timings(v) for k, v in x.items() if k != "seconds"}
    return [without_timings(v) for v in x] if isinstance(x, list) else x


def command(args, jobs: int, out: Path) -> list[str]:
    if args.train:
        return [
            *("maskdp-zoo", "train-zoo", "--domain", "walker", "--data", "mixed", "--model", *TRAINED),
            *("--steps", str(args.steps), "--jobs", str(jobs), "--run-root", str(out / "runs")),
            *("--export-root", str(out / "export")),
        ]
    domains = ["--domain", *args.domain] if args.domain else []
    return ["maskdp-zoo", "benchmark", "--small", "--no-plots", "--jobs", str(jobs), "--out", str(out), *domains]


def results(args, out: Path):
    if not args.train:
        return without_timings(json.loads((out / "benchmark.json").read_text()))
    return {p.parent.name: p.read_bytes() for p in sorted((out / "export").glob("*/model.safetensors"))}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--rounds", type=int, default=2, help="runs of each side, alternating")
    p.add_argument("--domain", nargs="+", default=[], help="benchmark: default its own (every zoo domain)")
    p.add_argument("--train", action="store_true", help="time train-zoo instead of the main job")
    p.add_argument("--steps", type=int, default=300, help="with --train: training steps of each model")
    args = p.parse_args()
    if shutil.which("maskdp-zoo") is None:
        sys.exit("maskdp-zoo is not on PATH: install the package first (see the README)")
    tmp = Path(tempfile.mkdtemp())
    if args.train:  # build the data (if missing) before any timing
        warm = ["maskdp-zoo", "train-zoo", "--domain", "walker", "--data", "mixed", "--model", "goal-mlp"]
        warm += ["--steps", "1", "--run-root", str(tmp / "warm"), "--export-root", str(tmp / "warm")]
        subprocess.run(warm, check=True, stdout=subprocess.DEVNULL)
    load = os.getloadavg()[0]
    seconds, outs = {1: [], args.jobs: []}, {}
    for r in range(args.rounds):
        for jobs in (1, args.jobs) if r % 2 == 0 else (args.jobs, 1):
            out = tmp / f"jobs{jobs}-round{r}"
            t0 = time.perf_counter()
            subprocess.run(command(args, jobs, out), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            seconds[jobs].append(round(time.perf_counter() - t0, 2))
            outs.setdefault(jobs, out)
    one, many = (statistics.median(seconds[j]) for j in (1, args.jobs))
    print(
        json.dumps(
            {
                "command": " ".join(command(args, args.jobs, Path("OUT"))),
                "cpus": os.cpu_count(),
                "load_before": round(load, 2),
                "seconds_one_process": seconds[1],
                f"seconds_{args.jobs}_jobs": seconds[args.jobs],
                f"ratio_one_process_over_{args.jobs}_jobs": round(one / many, 3),
                "same_results": results(args, outs[1]) == results(args, outs[args.jobs]),
            },
            indent=2,
        )
    )
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
