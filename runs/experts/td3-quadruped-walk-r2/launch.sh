#!/bin/bash
# Resume quadruped-walk TD3 (exploration std 1.0 -> 0.1 over 250k steps, seed 1; training
# episodes cut at 250 steps from step 358799 on) from its
# checkpoint here; run from anywhere, inside the venv of the README's commands.
cd "$(dirname "$0")/../../.."
exec maskdp-zoo train-expert --task quadruped-walk --steps 1000000 --seed 1 --threads 1 \
  --exploration-noise-start 1.0 --exploration-noise 0.1 --exploration-decay-steps 250000 \
  --stop-at-return 850 --snapshot-at 100000,300000,600000 --train-episode-steps 250 \
  --run-dir runs/experts/td3-quadruped-walk-r2 --export-dir runs/experts/td3-quadruped-walk-r2/export --no-progress
