#!/usr/bin/env bash
# The LeRobot preset (docs/lerobot.md): a LeRobot policy trained by LeRobot's own trainer on the
# confounded split's `dill export lerobot`, audited by dill on the shortcut protocol in-process
# (py: plug-in) and through `dill serve` (openpi protocol). Not part of `make repro`.
#
#   bash examples/lerobot_policy/run.sh                        # ACT, 2000 steps x batch 32, seed 0
#   STEPS=20 EPISODES=1 bash examples/lerobot_policy/run.sh    # a dry run of every stage (minutes)
#   REPORTS=reports bash examples/lerobot_policy/run.sh        # the row goes into the study's `dill report`
#
# Settings (environment): WORK (default /tmp/dill-lerobot: export, checkpoints, logs, the served
# audit), STORE (the confounded split's store; default data/confounded.h5, collected into WORK when
# missing), REPORTS (the report tree whose eval_external/RUN/ gets shortcut.json and model.json;
# default WORK/reports), RUN (default lerobot_act), STEPS, BATCH, SEED, EPISODES (shortcut episodes
# per condition; default params.yaml's), SERVED_EPISODES (the served audit's, default EPISODES),
# SAVE_FREQ (lerobot-train checkpoints every SAVE_FREQ steps; default: only at the end),
# PORT (default 8766, loopback), STAGES (any of "export train evaluate serve", default all),
# PARAMS (default params.yaml).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
WORK="$(mkdir -p "${WORK:-/tmp/dill-lerobot}" && cd "${WORK:-/tmp/dill-lerobot}" && pwd)"
STORE="${STORE:-$REPO/data/confounded.h5}"
REPORTS="$(mkdir -p "${REPORTS:-$WORK/reports}" && cd "${REPORTS:-$WORK/reports}" && pwd)"
RUN="${RUN:-lerobot_act}"
STEPS="${STEPS:-2000}"
BATCH="${BATCH:-32}"
SEED="${SEED:-0}"
PORT="${PORT:-8766}"
STAGES="${STAGES:-export train evaluate serve}"
PARAMS="$(realpath "${PARAMS:-$REPO/params.yaml}")"
DILL="${DILL:-$REPO/.venv/bin/dill}"
LEROBOT_PYTHON="${LEROBOT_PYTHON:-$REPO/.venv-lerobot/bin/python}"
LEROBOT_BIN="$(dirname "$LEROBOT_PYTHON")"
PLUGIN="py:$HERE/lerobot_plugin.py:make_policy"
# LeRobot and the Hugging Face libraries must not reach a hub: the dataset is local, the backbone untrained
export HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 HF_HOME="$WORK/hf" LEROBOT_PYTHON
export LEROBOT_POLICY="$WORK/train/checkpoints/last/pretrained_model"
EVAL_SET=(--params "$PARAMS")
[ -n "${EPISODES:-}" ] && EVAL_SET+=(--set "evaluate.shortcut.episodes_per_condition=$EPISODES")
# the served audit may be a subset: the first SERVED_EPISODES of each condition (default: all of them)
SERVED_SET=(--params "$PARAMS")
[ -n "${SERVED_EPISODES:-${EPISODES:-}}" ] && \
  SERVED_SET+=(--set "evaluate.shortcut.episodes_per_condition=${SERVED_EPISODES:-$EPISODES}")
has() { [[ " $STAGES " == *" $1 "* ]]; }
log() { printf '\033[1;34m[lerobot-preset]\033[0m %s\n' "$*"; }

make -C "$REPO" --no-print-directory lerobot-env

if has export; then
  if [ ! -f "$STORE" ]; then
    log "no $STORE: collecting the confounded split into $WORK/data"
    (cd "$WORK" && "$DILL" collect --split confounded --params "$PARAMS" --set collect.out_dir="$WORK/data")
    STORE="$WORK/data/confounded.h5"
  fi
  "$DILL" export lerobot "$STORE" "$WORK/lerobot" --force
fi

if has train; then
  # ACT, the smallest LeRobot policy that trains on 2 CPU cores here: 64 px images, ResNet-18 from
  # scratch (its ImageNet weights would come from a hub), a chunk of 8 actions of which 4 are
  # executed (dill's own policies' chunk and replanning), a 256-wide transformer with 2 encoder layers
  log "lerobot-train: ACT, $STEPS steps x batch $BATCH, seed $SEED"
  rm -rf "$WORK/train"
  t0=$SECONDS
  "$LEROBOT_BIN/lerobot-train" \
    --dataset.repo_id=local/dill_confounded --dataset.root="$WORK/lerobot" --dataset.use_imagenet_stats=false \
    --policy.type=act --policy.device=cpu --policy.push_to_hub=false --policy.pretrained_backbone_weights=null \
    --policy.chunk_size=8 --policy.n_action_steps=4 --policy.dim_model=256 --policy.dim_feedforward=1024 \
    --policy.n_encoder_layers=2 --policy.n_vae_encoder_layers=2 \
    --policy.optimizer_lr=1e-4 --policy.optimizer_lr_backbone=1e-4 \
    --batch_size="$BATCH" --steps="$STEPS" --num_workers=1 --log_freq="$(( STEPS < 50 ? STEPS : 50 ))" --save_freq="${SAVE_FREQ:-$STEPS}" \
    --seed="$SEED" --wandb.enable=false --output_dir="$WORK/train" > "$WORK/train.log" 2>&1 \
    || { tail -n 30 "$WORK/train.log" >&2; log "lerobot-train failed; log: $WORK/train.log"; exit 1; }
  seconds=$((SECONDS - t0))
  "$LEROBOT_PYTHON" "$HERE/record_model.py" "$LEROBOT_POLICY" "$WORK/train.log" "$seconds" \
    "$REPORTS/eval_external/$RUN/model.json" "LeRobot ACT"
fi

if has evaluate; then
  log "dill evaluate --protocol shortcut, in-process ($PLUGIN)"
  "$DILL" evaluate --protocol shortcut --policy "$PLUGIN" --run "$RUN" \
    --set evaluate.reports_dir="$REPORTS/eval_external" "${EVAL_SET[@]}"
fi

if has serve; then
  log "dill serve (openpi protocol) on 127.0.0.1:$PORT, then dill evaluate through it"
  "$DILL" serve --policy "$PLUGIN" --port "$PORT" 2> "$WORK/serve.log" &
  SERVER=$!
  # the server builds the plug-in per connection: a LeRobot worker that loads torch and the
  # checkpoint (seconds on a busy CPU) before the metadata goes out, hence connect_timeout
  trap 'kill $SERVER 2>/dev/null || true' EXIT
  "$DILL" evaluate --protocol shortcut --policy "ws://127.0.0.1:$PORT" --run "${RUN}_served" \
    --set evaluate.reports_dir="$WORK/served" --set evaluate.external.wait_for_server=300 \
    --set evaluate.external.connect_timeout=120 "${SERVED_SET[@]}"
  kill $SERVER 2>/dev/null || true
  python3 "$HERE/compare_audits.py" "$REPORTS/eval_external/$RUN/shortcut_episodes.json" \
    "$WORK/served/${RUN}_served/shortcut_episodes.json" "$WORK/served/served_vs_in_process.json"
fi
log "done: $REPORTS/eval_external/$RUN/ (shortcut.json, model.json); served audit: $WORK/served/"
