# tether — the two Quick start commands are `make pilot` and `make test`.
SHELL := /bin/bash
CARGO ?= cargo
export PATH := $(CURDIR)/.venv/bin:$(PATH)

.PHONY: pilot test setup lint unit bench

## pilot: build tether (release) and run it on the embedded simulator
## (until the interactive console lands, an open-loop dive: the vehicle and 60 s of gentle surge)
pilot: setup
	$(CARGO) run --release --quiet --bin tether -- vehicle
	$(CARGO) run --release --quiet --bin tether -- simulate --seconds 60 --wrench 3,0,2,0,0,0.05

## test: the whole suite — formatting, clippy (-D warnings), every crate's tests
test: setup lint unit

setup:
	@scripts/setup.sh

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings

unit:
	$(CARGO) test --workspace --locked --no-fail-fast

## bench: criterion benchmarks and tether bench (release)
bench:
	$(CARGO) bench -p tether-plant -p tether-autopilot
	$(CARGO) run --release --quiet --bin tether -- bench controller
	$(CARGO) run --release --quiet --bin tether -- bench plant
