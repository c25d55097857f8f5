# Each target is one command from a fresh clone.
export MUJOCO_GL ?= egl
PY := .venv/bin/python

.PHONY: setup run test test-fast lint bench mutation

.venv/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $@

setup: .venv/.installed

## Main job: evaluate the shipped learned controller on the standard stairs and write a video.
run: setup
	.venv/bin/flipper-rl eval --policy pretrained --episodes 20 --seed 0
	.venv/bin/flipper-rl video --policy pretrained --out climb.mp4

## Full test suite (slow learning tests included) and lint, as CI runs it; two workers (pytest-xdist)
## keep both cores busy.
test: setup
	.venv/bin/ruff check src tests
	.venv/bin/python -m pytest -q -n 2; rc=$$?; [ $$rc -eq 5 ] && rc=0; exit $$rc

## Fast tests only.
test-fast: setup
	.venv/bin/python -m pytest -q -n 2 -m "not slow"

bench: setup
	.venv/bin/flipper-rl bench env --json
	.venv/bin/flipper-rl bench update --json

## Mutation testing of the result-critical modules (slow: not part of test/CI); scores in docs/testing.md.
## Some modules only: make mutation MODULES="rewards replay".
mutation: setup
	.venv/bin/python scripts/mutation.py $(MODULES)
