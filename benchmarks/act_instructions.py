"""Batch-1 `act()` against its bare model call in instructions executed, which load does not
move, beside the same ratio in wall time measured in the same run.

    python benchmarks/act_instructions.py [--calls 200] [--repeats 200]

`model_speed.py` times `act()` on one goal observation (an episode's first decision, zoo-size
MaskDP, walker dimensions) against the model call it makes. On a shared machine that ratio
moves with the hour. The count of instructions a call executes does not: each path runs under
valgrind's callgrind in a fresh process, once with `--calls` calls and once with none, after
the same warm-up, and the difference over the calls is its instructions per call. Two such
processes run at a time, a few minutes each; valgrind must be on PATH. Under valgrind the
CPU reports no AVX-512, so torch's own kernels take their AVX2 forms there (oneDNN's and
OpenBLAS's are pinned to AVX2 anyway); at batch 1 most instructions are Python and dispatch.

Printed: instructions per call of both paths and their ratio; the wall-time ratio of the same
two paths (interleaved, in this process); instructions per microsecond of the model call and
of what `act()` adds to it, which is where the wall-time ratio and the instruction ratio part
ways; and, timed in the same rounds, `act()` with its model call replaced by that call's
result: what act adds, run without the model in between (the model call plus that, over the
model call, is the ratio act would have if its work cost there what it costs alone).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

from maskdp_zoo import MaskDP, preset

sys.path.insert(0, str(Path(__file__).resolve().parent))
from model_speed import bare_call, interleaved, one_decision  # noqa: E402  (the paths model_speed times)

WARM_UP = 20
PATHS = ("act1", "forward1")


def paths() -> dict:
    """`act()` at batch 1, its bare model call, and `act()` with that call replaced by its
    result, computed once (what act adds, run without the model between its calls)."""
    torch.manual_seed(0)
    policy = MaskDP(preset("maskdp", "zoo", obs_dim=24, action_dim=6, domain="walker")).eval()
    act1, inputs, first = one_decision(policy)
    with torch.inference_mode():
        result = policy.model.inpaint(*inputs, read_actions=first)

    def act1_without_model():
        policy.model.inpaint = lambda *args, **kwargs: result
        try:
            return act1()
        finally:
            del policy.model.inpaint  # the class's method again

    forward1 = lambda: bare_call(policy, inputs, first)  # noqa: E731
    return {"act1": act1, "forward1": forward1, "act1_without_model": act1_without_model}


def child(path: str, calls: int) -> None:
    """Warm up, then make `calls` calls of one path (what callgrind counts)."""
    call = paths()[path]
    for _ in range(WARM_UP + calls):
        call()


def instructions(runs: list[tuple[str, int]]) -> dict:
    """Total instructions of each (path, calls) child process under callgrind, two at a time."""
    counts, pending = {}, list(runs)
    with tempfile.TemporaryDirectory() as tmp:
        while pending:
            batch, pending = pending[:2], pending[2:]
            procs = {
                run: subprocess.Popen(
                    [
                        "valgrind",
                        "--tool=callgrind",
                        f"--callgrind-out-file={tmp}/{run[0]}-{run[1]}.out",
                        sys.executable,
                        __file__,
                        "--child",
                        run[0],
                        str(run[1]),
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                    text=True,
                )
                for run in batch
            }
            for run, proc in procs.items():
                _, err = proc.communicate()
                found = re.search(r"I\s+refs:\s+([\d,]+)", err)
                if proc.returncode != 0 or found is None:
                    raise RuntimeError(f"callgrind run {run} failed (exit {proc.returncode}):\n{err[-2000:]}")
                counts[run] = int(found.group(1).replace(",", ""))
    return counts


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--calls", type=int, default=200, help="calls counted per path")
    p.add_argument("--repeats", type=int, default=200, help="wall-time rounds per path")
    p.add_argument("--child", nargs=2, metavar=("PATH", "CALLS"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.calls < 1 or args.repeats < 1:
        p.error(f"--calls and --repeats must be at least 1; got {args.calls} and {args.repeats}")
    torch.set_num_threads(1)
    if args.child:
        return child(args.child[0], int(args.child[1]))
    if shutil.which("valgrind") is None:
        sys.exit("act_instructions.py counts instructions with valgrind, which is not on PATH")
    counts = instructions([(path, n) for path in PATHS for n in (0, args.calls)])
    per_call = {path: (counts[(path, args.calls)] - counts[(path, 0)]) / args.calls for path in PATHS}
    seconds = interleaved(paths(), args.repeats)
    act, fwd = per_call["act1"], per_call["forward1"]
    t_act, t_fwd, t_alone = (seconds[k] * 1e6 for k in ("act1", "forward1", "act1_without_model"))
    print(
        json.dumps(
            {
                "instructions_per_call_act": round(act),
                "instructions_per_call_model_call": round(fwd),
                "instruction_ratio_act_over_model_call": round(act / fwd, 3),
                "wall_us_act": round(t_act, 1),
                "wall_us_model_call": round(t_fwd, 1),
                "wall_ratio_act_over_model_call": round(t_act / t_fwd, 3),
                "wall_us_act_without_model": round(t_alone, 1),
                "wall_ratio_model_call_plus_act_alone_over_model_call": round((t_fwd + t_alone) / t_fwd, 3),
                "instructions_per_us_model_call": round(fwd / t_fwd),
                "instructions_per_us_what_act_adds": round((act - fwd) / (t_act - t_fwd)) if t_act > t_fwd else None,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
