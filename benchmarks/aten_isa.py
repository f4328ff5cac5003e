"""Do a transformer policy's rollouts depend on torch's own CPU kernels? One recorded cell of
the README's walker table, redone in fresh processes under ATen's AVX2 kernels (the pinned
path, `maskdp_envs.kernels`) and, on an AVX-512 CPU, its AVX-512 ones, each set against the
per-entry scores recorded in `results/limit100/`.

    python benchmarks/aten_isa.py                                  # MaskDP, walker-walk multi-goal
    python benchmarks/aten_isa.py --model goal-mlp-walker --method Goal-MLP --limit 20

On an AVX2 CPU there is one path. On an AVX-512 one, ATen's LayerNorm, softmax and GELU round
differently in the last bits, and a 65-step multi-goal episode grows that into other scores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

from maskdp_envs import kernels

RUN = """
import json, sys, torch
torch.set_num_threads(1)
import maskdp_zoo
from maskdp_envs import kernels
from maskdp_zoo.evaluation import evaluate
model, task, kind, limit = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
out = evaluate(maskdp_zoo.from_pretrained(model), task, kind, seeds=(0,), limit=limit, num_envs=16, progress=False)
print(json.dumps({"scores": out["entry_scores"]["0"], "paths": kernels.describe()}))
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="maskdp-walker")
    p.add_argument("--method", default="MaskDP (closed)", help="the method's name in the recorded table")
    p.add_argument("--task", default="walker-walk")
    p.add_argument("--kind", default="multigoal", choices=["goal", "multigoal"])
    p.add_argument("--limit", type=int, default=100, help="entries of suite seed 0 (at most the 100 recorded)")
    p.add_argument("--results", default="results/limit100/walker-reaching/benchmark.json")
    args = p.parse_args()
    rows = [
        r
        for r in json.load(open(args.results))
        if (r["method"], r["task"], r["kind"]) == (args.method, args.task, args.kind)
    ]
    if not rows:
        raise SystemExit(f"{args.results} records no {args.method} {args.task} {args.kind} row")
    recorded = np.array(rows[0]["entry_scores"]["0"][: args.limit])
    print(f"{args.model}, {args.task} {args.kind}, suite seed 0, first {len(recorded)} entries, 16 envs")
    print()
    print("| ATen path | max per-entry difference from the recorded scores | the recorded scores, bit for bit |")
    print("|---|---|---|")
    for cap in ("avx2", "avx512") if kernels.cpu_isa() == "AVX512" else ("avx2",):
        env = {**os.environ, "ATEN_CPU_CAPABILITY": cap, "OMP_NUM_THREADS": "1"}
        cmd = [sys.executable, "-c", RUN, args.model, args.task, args.kind, str(len(recorded))]
        out = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if out.returncode:
            raise SystemExit(f"the {cap} run failed: {out.stderr.strip().splitlines()[-1]}")
        got = json.loads(out.stdout.strip().splitlines()[-1])
        diff = float(np.abs(np.array(got["scores"]) - recorded).max())
        print(f"| {got['paths']} | {diff:.3g} | {'yes' if diff == 0 else 'no'} |")


if __name__ == "__main__":
    main()
