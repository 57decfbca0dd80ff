# Shared by scripts/setup.sh and scripts/setup_lerobot.sh (sourced): a virtual environment, pip with its
# output in a log (shown on failure), and the CPU build of torch. The caller sets VENV, PY and log().

# Create $VENV when missing and start a fresh pip log in it.
venv_create() {
  [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
  PIP_LOG="$VENV/setup-pip.log"
  : > "$PIP_LOG"
}

# pip in $VENV; its output goes to the log (this machine's pip prints a warning per package).
pip_() {
  "$VENV/bin/python" -m pip --disable-pip-version-check "$@" >>"$PIP_LOG" 2>&1 \
    || { tail -n 30 "$PIP_LOG" >&2; log "pip failed; full log: $PIP_LOG"; exit 1; }
}

# torch 2.13.0, the CPU build, unless $VENV has it: a plain `pip install torch` pulls a multi-GB CUDA
# build. From the wheel on disk, else from $DILL_TORCH_INDEX_URL. Arguments go to pip (e.g. --no-deps).
install_cpu_torch() {
  "$VENV/bin/python" -c 'import torch, sys; sys.exit(torch.__version__ != "2.13.0+cpu")' 2>/dev/null && return 0
  local wheel
  wheel=$(ls /opt/wheels/torch-2.13.0+cpu-*.whl 2>/dev/null | head -n1 || true)
  if [ -n "$wheel" ]; then
    log "installing torch 2.13.0 (CPU) from $wheel"
    pip_ install "$@" "$wheel"
  elif [ -n "${DILL_TORCH_INDEX_URL:-}" ]; then
    # the CPU build's package index, as this machine's pip is configured to reach it
    log "installing torch 2.13.0 (CPU) from \$DILL_TORCH_INDEX_URL"
    pip_ install "$@" torch==2.13.0 --index-url "$DILL_TORCH_INDEX_URL"
  else
    log "no torch 2.13.0 CPU wheel in /opt/wheels: put one there, or set DILL_TORCH_INDEX_URL to a package"
    log "index that serves the CPU build (a plain 'pip install torch' pulls a multi-GB CUDA build)"
    exit 1
  fi
}
