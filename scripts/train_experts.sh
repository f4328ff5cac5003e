#!/usr/bin/env bash
# Train the eight TD3 experts in two queues side by side (one CPU thread each, nice 10).
#
#   nohup bash scripts/train_experts.sh > runs/experts/launcher.log 2>&1 &   # start / resume
#   bash scripts/train_experts.sh status                                    # progress of every task
#   bash scripts/train_experts.sh stop                                      # checkpoint and stop
#
# Each task is one `maskdp-zoo train-expert` call logging to runs/experts/td3-<task>/train.log
# (appended). Rerunning the launcher resumes: a finished task (step target or
# --stop-at-return reached) returns at once, an unfinished one resumes from its checkpoint.
# A task stopped by a signal (exit 130) or killed stops its queue; an error moves on.
#
# Targets (deterministic 1000-step return): walker stand >= 900, walk >= 850, run >= 500,
# cheetah run >= 500, run_backward >= 400, quadruped walk >= 600, run >= 400; Jaco reach
# (250-step episodes) >= 200. The
# --stop-at-return values below leave a margin above them (a periodic evaluation is 5
# episodes; the final one, 10, must still reach the target).
set -u
cd "$(dirname "$0")/.."
ROOT=runs/experts
mkdir -p "$ROOT"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONUNBUFFERED=1

# task  steps  stop-at-return  snapshot steps
QUEUE_A=(
  "walker-stand    300000  940 20000,50000,100000,200000"
  "walker-walk     600000  920 30000,100000,200000,400000"
  "walker-run     1000000  560 50000,200000,400000,700000"
  "quadruped-run  1500000  520 50000,200000,500000,900000"
)
QUEUE_B=(
  "cheetah-run           500000  620 30000,100000,200000,350000"
  "cheetah-run_backward  500000  460 30000,100000,200000,350000"
  "quadruped-walk       1000000  750 50000,200000,400000,700000"
  "jaco-reach            500000  225 20000,60000,150000"
)

run_queue() {
  local name=$1; shift
  echo $BASHPID > "$ROOT/queue-$name.pid"
  local spec task steps stop snaps dir rc
  for spec in "$@"; do
    read -r task steps stop snaps <<< "$spec"
    dir="$ROOT/td3-$task"
    mkdir -p "$dir"
    echo "[$(date '+%F %T')] queue $name: $task (steps $steps, stop at $stop)"
    nice -n 10 maskdp-zoo train-expert --task "$task" --steps "$steps" --threads 1 --overwrite-bundled \
      --stop-at-return "$stop" --snapshot-at "$snaps" >> "$dir/train.log" 2>&1 &
    echo $! > "$ROOT/queue-$name.child.pid"
    wait $!
    rc=$?
    rm -f "$ROOT/queue-$name.child.pid"
    echo "[$(date '+%F %T')] queue $name: $task exited with $rc"
    if [ "$rc" -ge 128 ]; then
      echo "[$(date '+%F %T')] queue $name: stopped (signal); rerun the launcher to resume"
      break
    fi
  done
  rm -f "$ROOT/queue-$name.pid"
}

case "${1:-run}" in
  run)
    if ! maskdp-zoo --help > /dev/null 2>&1; then
      echo "maskdp-zoo is not installed here (pip install torch==2.13.0 && pip install -e .); not starting"; exit 1
    fi
    for q in A B; do
      if [ -f "$ROOT/queue-$q.pid" ] && kill -0 "$(cat "$ROOT/queue-$q.pid")" 2>/dev/null; then
        echo "queue $q is already running (pid $(cat "$ROOT/queue-$q.pid")); not starting another"; exit 1
      fi
    done
    run_queue A "${QUEUE_A[@]}" &
    run_queue B "${QUEUE_B[@]}" &
    wait
    echo "[$(date '+%F %T')] all queues done"
    ;;
  stop)
    for q in A B; do
      f="$ROOT/queue-$q.child.pid"
      if [ -f "$f" ]; then
        echo "queue $q: SIGTERM to train-expert pid $(cat "$f") (it writes a checkpoint, then exits)"
        kill -TERM "$(cat "$f")"
      fi
    done
    ;;
  status)
    for d in "$ROOT"/td3-*/; do
      t=$(basename "$d")
      last=$(tail -n 1 "$d/eval.csv" 2>/dev/null)
      ck=$(python -c "import json,sys; c=json.load(open(sys.argv[1])); print(c['step'], c.get('stopped') or '')" \
           "$d/checkpoint.json" 2>/dev/null)
      echo "$t: checkpoint step/stopped: ${ck:--}; last eval (step,wall_s,mean,std): ${last:--}"
    done
    ;;
  *)
    echo "usage: $0 [run|stop|status]"; exit 2 ;;
esac
