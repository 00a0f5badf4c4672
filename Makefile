# tether — the two Quick start commands are `make pilot` and `make test`.
SHELL := /bin/bash
CARGO ?= cargo
export PATH := $(CURDIR)/.venv/bin:$(PATH)

.PHONY: pilot test setup lint unit bench screenshots

## pilot: build tether (release) and fly the embedded simulator from the terminal UI
## (gamepad if one is connected, keyboard otherwise; Rerun viewer when there is a display)
pilot: setup
	$(CARGO) run --release --quiet --bin tether -- pilot $(ARGS)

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
	$(CARGO) bench -p tether-plant -p tether-autopilot -p tether-transport
	$(CARGO) run --release --quiet --bin tether -- bench controller
	$(CARGO) run --release --quiet --bin tether -- bench plant
	$(CARGO) run --release --quiet --bin tether -- bench pilot
	scripts/bench-link.sh

## screenshots: the default blueprint in rerun's native viewer under Xvfb (docs/screenshots/viewer.png),
## checked: the hull's yellow covers 0.1–10 % of the 3D view
screenshots: setup
	scripts/screenshot.sh
