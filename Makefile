# The two commands of the README. Each one sets everything up by itself (idempotent).
SHELL := /bin/bash
VENV ?= .venv
export MUJOCO_GL ?= egl
export DVC_NO_ANALYTICS := 1
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: setup repro test bench

setup:
	@DILL_VENV=$(VENV) bash scripts/setup.sh

repro: setup
	dvc repro

test: setup
	python -m pytest tests -n auto --maxprocesses 2 --dist loadgroup --durations=15

bench: setup
	python benchmarks/sim_throughput.py
