"""Train a zoo policy with `fit`, on one process or several (DistributedDataParallel).

One process:
    python examples/train_ddp.py --data DIR --run-dir runs/maskdp-walker --steps 2000

Two CPU processes (gloo), the same global batch, so the same result up to float rounding:
    OMP_NUM_THREADS=1 torchrun --standalone --nproc_per_node=2 examples/train_ddp.py \
        --data DIR --run-dir runs/maskdp-walker --steps 2000 --batch-size 64

On a CUDA machine add `--device cuda` (NCCL, one GPU per process). Without `--data`, rank 0
first collects `--episodes` random-policy episodes of `--env` into RUN_DIR/data. Run the same
command again to resume from the last checkpoint in RUN_DIR.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import torch
import torch.distributed as dist

from maskdp_zoo.data import TrajectoryDataset, collect
from maskdp_zoo.models.configs import preset
from maskdp_zoo.policies import POLICY_CLASSES


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="maskdp", choices=sorted(POLICY_CLASSES))
    ap.add_argument("--preset", default="tiny", choices=["tiny", "zoo", "paper"])
    ap.add_argument("--data", nargs="+", help="episode directories (ExoRL format); several = multi-task")
    ap.add_argument("--env", default="maskdp/walker-walk-v0", help="env to collect from when --data is not given")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--domain", default=None, help="domain stored in the config (default: from --env)")
    ap.add_argument("--run-dir", required=True)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--batch-size", type=int, default=64, help="global batch, split over the processes")
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log-every", type=int, default=50)
    ap.add_argument("--checkpoint-every", type=int, default=500)
    ap.add_argument("--device", default=None, help="cpu or cuda (default: cuda per rank if available under torchrun)")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads per process")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)

    data = args.data
    if data is None:  # rank 0 collects, the others wait for it
        data = [str(Path(args.run_dir) / "data")]
        distributed = int(os.environ.get("WORLD_SIZE", "1")) > 1
        if distributed and not dist.is_initialized():
            cuda = (args.device or ("cuda" if torch.cuda.is_available() else "cpu")).startswith("cuda")
            if cuda:
                torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
            dist.init_process_group("nccl" if cuda else "gloo")  # fit uses this group
        if int(os.environ.get("RANK", "0")) == 0 and not any(Path(data[0]).glob("*.npz")):
            collect(args.env, "random", args.episodes, 0.0, args.seed, data[0], progress=False)
        if distributed:
            dist.barrier()
    dataset = TrajectoryDataset.from_directories(data)
    domain = args.domain if args.domain is not None else args.env.split("/")[-1].split("-")[0]

    torch.manual_seed(args.seed)  # the same initial weights on every rank (DDP also broadcasts rank 0's)
    config = preset(args.model, args.preset, obs_dim=dataset.obs_dim, action_dim=dataset.action_dim, domain=domain)
    policy = POLICY_CLASSES[args.model](config)
    out = policy.fit(
        dataset,
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        run_dir=args.run_dir,
        log_every=args.log_every,
        checkpoint_every=args.checkpoint_every,
        progress=not args.no_progress,
        device=args.device,
    )
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"step {out['step']}: {out['final']}; saved to {Path(args.run_dir) / 'final'}")
    if dist.is_initialized():  # the group this script created (fit destroys only its own)
        dist.destroy_process_group()


if __name__ == "__main__":
    main()
