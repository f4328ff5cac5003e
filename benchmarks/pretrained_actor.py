"""What each pretrained trunk already knows how to do before offline RL: the return of its
offline-RL actor with the source's own action head in place of the fresh one.

    python benchmarks/pretrained_actor.py [--tasks walker-walk walker-run walker-stand] [--episodes 10]

With context 1, `gpt`'s actor reads the state token's output, where GPT's action head
predicts the action it was pretrained to clone; `maskdp-decoder`'s reads the masked action
slot of one step, where MaskDP's action head inpaints it (`tests/test_offline.py` checks that
this is MaskDP's own inpainting). `maskdp-decoder-window` decodes the step followed by mask
tokens over MaskDP's whole pretraining context. `maskdp-history` is the decoder-trunk actor
that also reads the window's earlier actions (`actor_reads="states+actions"`), over the last
`--history` steps and the current one, with the bidirectional attention MaskDP was pretrained
with: MaskDP inpainting the current action from those states and the actions it took, as its
closed-loop acting sees them (in pretraining at least one action of every window is
visible). Nothing is trained: each row is a zero-shot behaviour-cloning policy of the
near-expert data the source was pretrained on, evaluated on the finetuning grid's episodes
(reset seeds `EVAL_SEED` + j). The fresh-head actors the grid starts from are step 0 of its
curves.
"""

from __future__ import annotations

import argparse
import json

import torch

from maskdp_zoo import OfflineTD3, from_pretrained
from maskdp_zoo.evaluation.returns import episode_returns
from maskdp_zoo.zoo.finetune import EVAL_SEED, make_policy

SOURCES = {"gpt": "gpt", "maskdp-decoder": "maskdp", "maskdp-decoder-window": "maskdp", "maskdp-history": "maskdp"}


def history_actor(name: str, decoder_depth: int, domain: str, task: str, history: int):
    """The decoder-trunk actor reading the window's earlier actions, with bidirectional
    attention as MaskDP's encoder was pretrained with: with MaskDP's action head, it is MaskDP
    inpainting the current action (`tests/test_offline.py`)."""
    return OfflineTD3.from_source(
        name, task, domain=domain, context=history + 1, attention="bidirectional",
        decoder_blocks=decoder_depth, actor_reads="states+actions",
    )  # fmt: skip


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["walker-walk", "walker-run", "walker-stand"])
    p.add_argument("--methods", nargs="+", default=list(SOURCES), choices=list(SOURCES))
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--history", type=int, default=4, help="maskdp-history: past steps visible (default 4)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    for name in args.tasks:
        domain, _, task = name.partition("-")
        for method in args.methods:
            source = from_pretrained(f"{SOURCES[method]}-{domain}")
            if method == "maskdp-history":
                source_name = f"{SOURCES[method]}-{domain}"
                policy = history_actor(source_name, source.config.decoder_depth, domain, task, args.history)
            else:
                policy = make_policy(method, domain, task)
            policy.actor.head.load_state_dict(source.model.action_head.state_dict())
            policy.eval()
            r = episode_returns(policy, domain, task, args.episodes, EVAL_SEED)
            row = {"task": name, "method": method, "mean": round(float(r.mean()), 1)}
            rows.append({**row, "std": round(float(r.std()), 1), "episodes": args.episodes})
            print(json.dumps(rows[-1]), flush=True)
    print("\n| task | " + " | ".join(args.methods) + " |")
    print("|---|" + "---|" * len(args.methods))
    for name in args.tasks:
        cells = [f"{r['mean']:.1f} ± {r['std']:.1f}" for r in rows if r["task"] == name]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
