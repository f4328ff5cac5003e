#!/usr/bin/env bash
# Train the zoo (4 models x 3 domains) in two single-thread queues side by side, in the
# background, resumably. Run it once the domain's experts meet their targets
# (`bash scripts/train_experts.sh status`); datasets are built on first use.
#
#   nohup setsid bash scripts/train_zoo.sh > runs/zoo/launcher.log 2>&1 < /dev/null &
#
# Each call is `maskdp-zoo train-zoo`, which resumes from runs/zoo/<model>-<domain>/ and
# exports checkpoints/<model>-<domain>/. Rerun the same line to continue after a stop.
set -u
cd "$(dirname "$0")/.."
mkdir -p runs/zoo
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONUNBUFFERED=1
STEPS=${STEPS:-20000}
BATCH=${BATCH:-64}
LR=${LR:-1e-3}

queue() {
  for spec in "$@"; do
    read -r domain model <<< "$spec"
    echo "[$(date '+%F %T')] $model-$domain: $STEPS steps, batch $BATCH, lr $LR"
    nice -n 10 maskdp-zoo train-zoo --domain "$domain" --model "$model" --steps "$STEPS" --batch-size "$BATCH" \
      --lr "$LR" --threads 1 >> "runs/zoo/$model-$domain.log" 2>&1
    echo "[$(date '+%F %T')] $model-$domain exited with $?"
  done
}

queue "walker maskdp" "walker goal-mlp" "cheetah maskdp" "cheetah goal-mlp" "quadruped maskdp" "quadruped goal-mlp" &
queue "walker goal-gpt" "walker gpt" "cheetah goal-gpt" "cheetah gpt" "quadruped goal-gpt" "quadruped gpt" &
wait
