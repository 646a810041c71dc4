# cableplug: set-up and everyday commands. Each target bootstraps first (idempotent: system
# libraries through apt-get when missing, .venv from pyproject.toml).
#   make run ARGS="--config deploy/cableplug.toml"    make test    make bench BENCH=bus
.PHONY: bootstrap run test bench lint format

ARGS ?=
BENCH ?= bus

bootstrap:
	deploy/scripts/bootstrap.sh

run: bootstrap
	.venv/bin/cableplug run $(ARGS)

test: bootstrap
	.venv/bin/python -m pytest -q $(ARGS)

bench: bootstrap
	.venv/bin/cableplug bench $(BENCH) $(ARGS)

lint: bootstrap
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	.venv/bin/mypy

format: bootstrap
	.venv/bin/ruff format .
