# The two commands of the README. Each one sets everything up by itself (idempotent).
SHELL := /bin/bash
VENV ?= .venv
export MUJOCO_GL ?= egl
export DVC_NO_ANALYTICS := 1
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: setup repro quick test bench

setup:
	@DILL_VENV=$(VENV) bash scripts/setup.sh

repro: setup
	dvc repro

# every stage in minutes on configs/quick.yaml, in quick/ (its report is not a result)
quick: setup
	bash scripts/quick.sh

test: setup
	python -m pytest tests -n auto --maxprocesses 2 --dist loadgroup --durations=15

bench: setup
	python benchmarks/sim_throughput.py

# the LeRobot environment (.venv-lerobot): tests/test_lerobot_dataset.py, examples/lerobot_policy/ (docs/lerobot.md)
lerobot-env:
	@bash scripts/setup_lerobot.sh
