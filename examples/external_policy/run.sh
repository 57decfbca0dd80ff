#!/usr/bin/env bash
# The worked example of docs/remote.md, end to end: demonstrations -> `dill export lerobot` ->
# a policy trained outside dill (ridge_policy.py) -> audited in-process (py:) and through a
# policy server (ws://, openpi protocol), on the shortcut diagnostic and the robustness protocol.
#
#   bash examples/external_policy/run.sh                     # the default budget (params.yaml)
#   PARAMS=configs/smoke.yaml SET="--set evaluate.max_steps.pick=6" bash examples/external_policy/run.sh
#
# WORK (default /tmp/dill-external) receives the data, the weights and the reports; DILL is how
# to call dill (default: dill); PORT the server's port (default 8765, loopback only).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
WORK="${WORK:-/tmp/dill-external}"
PARAMS="$(realpath "${PARAMS:-params.yaml}")"
PORT="${PORT:-8765}"
DILL="${DILL:-dill}"
PYTHON="${PYTHON:-python}"
read -r -a SET_ARGS <<< "${SET:-}"
mkdir -p "$WORK"
cd "$WORK"

# 1. demonstrations of the suite's confounded split, exported as a LeRobotDataset v3.0
$DILL collect --split confounded --params "$PARAMS" --set collect.out_dir="$WORK/data"
$DILL export lerobot "$WORK/data/confounded.h5" "$WORK/lerobot" --force

# 2. a policy trained outside dill, on the LeRobot files only
$PYTHON "$HERE/ridge_policy.py" train "$WORK/lerobot" "$WORK/ridge.npz"
export RIDGE_WEIGHTS="$WORK/ridge.npz"

# 3. audit it in-process: the plug-in interface (py:FILE:FACTORY)
for protocol in shortcut robustness; do
  $DILL evaluate --protocol "$protocol" --policy "py:$HERE/ridge_policy.py:make_policy" --run ridge_py \
    --params "$PARAMS" --set evaluate.reports_dir="$WORK/reports" "${SET_ARGS[@]}"
done

# 4. serve it over the openpi websocket protocol and audit it through the server
$DILL serve --policy "py:$HERE/ridge_policy.py:make_policy" --port "$PORT" 2> "$WORK/serve.log" &
SERVER=$!
trap 'kill $SERVER 2>/dev/null || true' EXIT
for protocol in shortcut robustness; do
  $DILL evaluate --protocol "$protocol" --policy "ws://127.0.0.1:$PORT" --run ridge_ws \
    --params "$PARAMS" --set evaluate.reports_dir="$WORK/reports" --set evaluate.external.wait_for_server=120 \
    "${SET_ARGS[@]}"
done
echo "reports: $WORK/reports/ridge_py/ (in-process) and $WORK/reports/ridge_ws/ (through the server)"
