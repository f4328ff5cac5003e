#!/bin/bash
# Train (or resume) the Jaco reach TD3 expert from its checkpoint here; run from anywhere,
# inside the venv of the README's commands.
cd "$(dirname "$0")/../../.."
exec maskdp-zoo train-expert --task jaco-reach --steps 500000 --seed 0 --threads 1 \
  --stop-at-return 225 --snapshot-at 20000,60000,150000 \
  --run-dir runs/experts/td3-jaco-reach --export-dir runs/experts/td3-jaco-reach/export --no-progress
