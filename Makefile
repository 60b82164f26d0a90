# myostim: the two commands of the README's quick start, and their parts.
#
#   make demo   release build; simulates the default knee under a 20 Hz quadriceps train
#               ramping to 420 µs; prints the final angle; writes out/demo_trajectory.csv
#               and its picture out/demo_trajectory.png; then synthesises paper 1's
#               strategies 1 (tracking) and 3 (point-to-point) on the default model,
#               prints their criteria (paper 1 Fig. 5) and writes the patterns, reports
#               and trajectories to out/synth_*
#   make test   every test: formatting and lints, cargo test for the workspace, the core
#               built (and linted) for the Cortex-M4F target, the Python wheel and pytest,
#               and the firmware run under QEMU (make firmware-test)
#
# Each target installs what it needs (the rustup target and components, a Python venv
# with maturin, numpy and pytest), so a fresh machine needs nothing else. Binaries and
# wheels are taken from where cargo puts them: its target directory (CARGO_TARGET_DIR,
# a config's build.target-dir, else ./target), asked of `cargo metadata`.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
export PATH := $(HOME)/.cargo/bin:$(PATH)

CARGO ?= cargo
THUMB := thumbv7em-none-eabihf
VENV := python/.venv
PY := $(VENV)/bin/python
# $(shell) does not see the exported PATH above (GNU make 4.3), hence its own.
TARGET_DIR := $(or $(shell PATH="$(HOME)/.cargo/bin:$$PATH" $(CARGO) metadata --format-version 1 --no-deps 2>/dev/null \
    | python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])' 2>/dev/null),$(CURDIR)/target)
MYOSTIM := $(TARGET_DIR)/release/myostim
WHEEL_DIR := $(TARGET_DIR)/wheels

.PHONY: demo test setup-rust setup-python lint rust-test thumb wheel python-test bench clean

demo: setup-rust
	$(CARGO) build --release -p myostim-cli
	mkdir -p out
	$(MYOSTIM) model show knee --out out/knee_default.toml
	$(MYOSTIM) simulate --model default \
	    --pattern examples/patterns/quadriceps_ramp_20hz.json \
	    --duration 5 --out out/demo_trajectory.csv
	$(MYOSTIM) plot out/demo_trajectory.csv --out out/demo_trajectory.png --title "Default knee, 20 Hz quadriceps train ramping to 420 µs (make demo)"
	for s in tracking point-to-point; do \
	    $(MYOSTIM) synthesize --strategy $$s --model default \
	        --out out/synth_$$s.json --report out/synth_$$s.report.json \
	        --trajectory out/synth_$$s.csv; \
	done
	$(MYOSTIM) plot out/synth_tracking.report.json --out out/synth_tracking.png
	$(MYOSTIM) plot out/synth_tracking.report.json \
	    out/synth_point-to-point.report.json --out out/synth_comparison.png
	$(MYOSTIM) synthesis-table out/synth_tracking.report.json \
	    out/synth_point-to-point.report.json

test: setup-rust lint rust-test thumb python-test firmware-test
	@echo "make test: all passed"

# The toolchain file names the channel, components and target; rustup installs what is
# missing (a no-op when everything is there).
setup-rust:
	@command -v rustup >/dev/null || { echo "rustup is required (https://rustup.rs)"; exit 1; }
	@rustup target list --installed | grep -qx $(THUMB) || rustup target add $(THUMB)
	@for c in rustfmt clippy; do rustup component list --installed | grep -q "^$$c" || rustup component add $$c; done

lint: setup-rust
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	$(CARGO) clippy -p myostim-core --target $(THUMB) -- -D warnings

rust-test: setup-rust
	$(CARGO) test --workspace

# The core must build for the MCU: no_std, no allocator.
thumb: setup-rust
	$(CARGO) build -p myostim-core --target $(THUMB) --release

# The firmware under QEMU (mps2-an386): lints it for the target, plays every golden
# pattern and compares the pulses and events with the host's byte for byte, runs the fault
# cases (installs qemu-system-arm with apt-get when it is missing). docs/firmware.md.
firmware-test: setup-rust
	cd firmware && $(CARGO) clippy --release -- -D warnings
	firmware/qemu-test.sh

$(VENV)/.stamp: python/requirements-dev.txt
	@if ! python3 -m venv --help >/dev/null 2>&1; then \
	    echo "installing python3-venv"; apt-get update -qq && apt-get install -y -qq python3-venv; fi
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -r python/requirements-dev.txt
	touch $@

setup-python: $(VENV)/.stamp

wheel: setup-rust setup-python
	rm -f $(WHEEL_DIR)/myostim-*.whl
	cd python && ../$(VENV)/bin/maturin build --release -o $(WHEEL_DIR)
	$(VENV)/bin/pip install -q --force-reinstall --no-deps $(WHEEL_DIR)/myostim-*.whl

python-test: wheel
	$(CARGO) build --release -q -p myostim-cli
	cd python && MYOSTIM_BIN=$(MYOSTIM) ../$(PY) -m pytest -q
	cd python && ../$(PY) -m mypy.stubtest myostim._native --allowlist stubtest-allowlist.txt --ignore-disjoint-bases

bench: setup-rust wheel
	$(CARGO) bench -p myostim-benches
	$(PY) benches/python/synthesis_baseline.py

clean:
	$(CARGO) clean
	rm -rf $(VENV) out
