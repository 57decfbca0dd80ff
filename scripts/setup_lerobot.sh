#!/usr/bin/env bash
# The LeRobot environment: a second venv (default .venv-lerobot) with lerobot 0.4.4, for the test
# that opens `dill export lerobot` output with LeRobot's own LeRobotDataset and for the worked
# example examples/lerobot_policy/ (docs/lerobot.md). Idempotent and quick when already done.
#
# Why a second venv: lerobot 0.4.4 pins huggingface-hub<0.36, and dill's `paper` extra
# (transformers 5) needs huggingface-hub>=1; it also pins torch<2.11 and torchvision<0.26, where
# dill runs the CPU build of torch 2.13.0. Here torch 2.13.0+cpu and torchvision 0.28.0 replace
# those two pins (LeRobot's ACT / Diffusion code runs on them); every other dependency is pinned
# in requirements-lerobot.lock and installed with --no-deps, so pip resolves nothing by itself
# (a torch range resolved by pip would pull a multi-GB CUDA build).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${LEROBOT_VENV:-.venv-lerobot}"
PY="${PYTHON:-python3}"
LEROBOT_VERSION=0.4.4
TORCHVISION_VERSION=0.28.0
log() { printf '\033[1;34m[setup-lerobot]\033[0m %s\n' "$*"; }
. scripts/venv_lib.sh

stamp_now=$(cat requirements-lerobot.lock scripts/setup_lerobot.sh scripts/venv_lib.sh examples/lerobot_policy/torchvision_cpu_shim.py \
  | sha256sum | cut -c1-16)
if [ -x "$VENV/bin/python" ] && [ "$(cat "$VENV/.dill-stamp" 2>/dev/null)" = "$stamp_now" ]; then
  exit 0
fi
t0=$(date +%s)
log "creating the LeRobot environment in $VENV"
venv_create
install_cpu_torch --no-deps
log "installing lerobot $LEROBOT_VERSION, torchvision $TORCHVISION_VERSION and the pinned dependencies"
pip_ install --no-deps -r requirements-lerobot.lock "torchvision==$TORCHVISION_VERSION" "lerobot==$LEROBOT_VERSION"

# PyPI's torchvision links its compiled ops against the CUDA build of torch; the shim lets its
# Python part import beside the CPU build (why: the shim's docstring). A .pth line loads it at start-up.
site=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
cp examples/lerobot_policy/torchvision_cpu_shim.py "$site/dill_torchvision_cpu_shim.py"
echo "import dill_torchvision_cpu_shim" > "$site/dill_torchvision_cpu_shim.pth"

log "checking that LeRobot's dataset, ACT and trainer import"
HF_HUB_OFFLINE=1 "$VENV/bin/python" -c '
import lerobot, torch, torchvision
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.act.modeling_act import ACTPolicy
import lerobot.scripts.lerobot_train
print(f"lerobot {lerobot.__version__}, torch {torch.__version__}, torchvision {torchvision.__version__}")' \
  >>"$PIP_LOG" 2>&1 || { tail -n 30 "$PIP_LOG" >&2; log "the LeRobot environment does not import; log: $PIP_LOG"; exit 1; }
tail -n 1 "$PIP_LOG"
echo "$stamp_now" > "$VENV/.dill-stamp"
log "ready in $(( $(date +%s) - t0 )) s: $VENV ($(du -sh "$VENV" | cut -f1))"
