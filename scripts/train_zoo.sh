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
# Empty: the zoo's recipe, TrainConfig.zoo(domain) (train-zoo --help shows it).
STEPS=${STEPS:-}
BATCH=${BATCH:-}
LR=${LR:-}
SNAPSHOT_AT=${SNAPSHOT_AT:-}  # e.g. 5000,10000: also keep the policy at these steps (learning curves)
QUEUES=${QUEUES:-2}  # 1: one queue (leaves the other core to expert training)
NICE=${NICE:-0}  # 0: the zoo takes precedence over expert training (nice 10) on shared cores

queue() {
  for spec in "$@"; do
    read -r domain model <<< "$spec"
    echo "[$(date '+%F %T')] $model-$domain: steps ${STEPS:-recipe}, batch ${BATCH:-recipe}, lr ${LR:-recipe}"
    nice -n "$NICE" maskdp-zoo train-zoo --domain "$domain" --model "$model" ${STEPS:+--steps "$STEPS"} \
      ${BATCH:+--batch-size "$BATCH"} ${LR:+--lr "$LR"} --threads 1 --overwrite-bundled ${SNAPSHOT_AT:+--snapshot-at "$SNAPSHOT_AT"} >> "runs/zoo/$model-$domain.log" 2>&1
    echo "[$(date '+%F %T')] $model-$domain exited with $?"
  done
}

# Balanced by measured cost at the zoo preset (1 thread, 40k steps, quadruped, the two queues
# side by side): MaskDP 50 min, Goal-GPT 42, GPT 77, Goal-MLP 7 (the model cards' wall times).
# A domain finishes before the next one starts.
DOMAINS=${DOMAINS:-walker cheetah quadruped jaco}
A=() B=()
for d in $DOMAINS; do A+=("$d maskdp" "$d goal-gpt"); B+=("$d gpt" "$d goal-mlp"); done
if [ "$QUEUES" = 1 ]; then
  queue "${A[@]}" "${B[@]}"
else
  queue "${A[@]}" &
  queue "${B[@]}" &
  wait
fi
