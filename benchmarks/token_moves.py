"""How MaskDP moves its tokens: `take_rows` (one index_select over the flattened tokens from
`GATHER_ROWS` rows on) and the decoder input's placement (`MaskDPModel._placed`) against the
torch.gather / torch.where code they replaced (kept in `model_speed.py` as the reference),
at the shapes acting and pretraining use.

    python benchmarks/token_moves.py [--threads 1]

Per shape (batch B, tokens L, moved rows M, width 64): microseconds per call of each path,
forward alone and forward + backward (timeit, best of 5), and the ratio old / new.
"""

from __future__ import annotations

import argparse
import json
import timeit

import torch
from model_speed import gather_placed, gather_rows  # the reference code, beside this file

from maskdp_zoo import MaskDP, preset
from maskdp_zoo.models.layers import take_rows

SHAPES = [(1, 64, 2), (1, 64, 34), (16, 64, 34), (32, 64, 2), (64, 64, 32), (64, 64, 6)]  # B, L, M


def best_us(fn, number: int = 200) -> float:
    fn()
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = MaskDP(preset("maskdp", "zoo", obs_dim=24, action_dim=6, domain="walker")).model
    W = model.cfg.width
    for B, L, M in SHAPES:
        tokens = torch.randn(B, L, W, requires_grad=True)
        rows = torch.stack([torch.randperm(L)[:M] for _ in range(B)])
        visible = torch.zeros(B, L, dtype=torch.bool).scatter_(1, rows, True)
        latent = torch.randn(B, M, W, requires_grad=True)
        paths = {
            "select": (lambda: take_rows(tokens, rows), lambda: gather_rows(tokens, rows)),
            "placement": (lambda: model._placed(latent, visible), lambda: gather_placed(model, latent, visible)),
        }
        out = {"B": B, "L": L, "M": M}
        for name, (new, old) in paths.items():
            for mode in ("forward", "forward_backward"):

                def run(f, backward=mode == "forward_backward"):
                    y = f()
                    if backward:
                        y.sum().backward()

                t_new, t_old = best_us(lambda: run(new)), best_us(lambda: run(old))
                out[f"{name}_{mode}_us_new"] = round(t_new, 1)
                out[f"{name}_{mode}_us_old"] = round(t_old, 1)
                out[f"{name}_{mode}_ratio_old_over_new"] = round(t_old / t_new, 2)
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
