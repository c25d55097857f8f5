# Each target is one command from a fresh clone.
export MUJOCO_GL ?= egl
PY := .venv/bin/python

.PHONY: setup run run-paper test test-fast lint bench mutation

.venv/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $@

setup: .venv/.installed

## Main job: the chair that carries a person. The shipped camera controller (pretrained-carry) with a 120 kg
## passenger on 20 held-out flights up and 20 down (seeds never used in training), and a video of a descent.
CARRY := --policy pretrained-carry --passenger-kg 120 --passenger-com-m 0.36 --seed 60000
run: setup
	.venv/bin/flipper-rl eval $(CARRY) --terrain heldout --episodes 20
	.venv/bin/flipper-rl eval $(CARRY) --terrain stairs-down-heldout --episodes 20
	.venv/bin/flipper-rl video $(CARRY) --terrain stairs-down-heldout --out carry.mp4

## The paper's chair (22 kg payload) and its shipped controller on the standard stairs, and a video of a climb.
run-paper: setup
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
