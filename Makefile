# Handhold: `make demo` and `make test` each do all set-up on a fresh machine.
.DEFAULT_GOAL := help
SHELL := /bin/bash

VENV     ?= .venv
PY       := $(VENV)/bin/python
PIP      := $(PY) -m pip
BUILT    := $(VENV)/.handhold-built
DEPS     := $(VENV)/.handhold-deps
# The Khronos glTF validator (npm), for the GLB tests; skipped with a note without node.
GLTF_VALIDATOR := $(VENV)/node/node_modules/gltf-validator/package.json
RUST_SRC := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml Cargo.lock

.PHONY: help setup build demo test test-rust lint pytest bench fuzz clean

help:
	@echo "make demo   set everything up, analyse the bundled mug, print where the outputs are"
	@echo "make test   set everything up and run every test and check"
	@echo "make bench  run the benchmarks in bench/ (slow; builds the CGAL peer)"
	@echo "make fuzz   fuzz every reader for FUZZ_SECONDS (default 1200) and print the goals;"
	@echo "            inputs that break a goal are kept in tests/fuzz/crashers/"

$(PY):
	python3 -m venv $(VENV)

$(DEPS): pyproject.toml | $(PY)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q "maturin>=1.7,<2" numpy "trimesh>=4" scipy networkx manifold3d scikit-image pygltflib \
	    matplotlib tqdm lxml lxml-stubs rtree charset-normalizer "lupa>=2.2" pytest hypothesis ruff mypy
	@command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup)"; exit 1; }
	@cargo clippy --version >/dev/null 2>&1 || rustup component add clippy
	touch $@

$(BUILT): $(DEPS) $(RUST_SRC)
	cd $(CURDIR) && VIRTUAL_ENV=$(CURDIR)/$(VENV) PATH=$(CURDIR)/$(VENV)/bin:$$PATH \
	    $(VENV)/bin/maturin develop --release -q
	touch $@

setup build: $(BUILT)

$(GLTF_VALIDATOR): | $(PY)
	@if command -v npm >/dev/null; then \
	    npm install --silent --no-audit --no-fund --prefix $(VENV)/node gltf-validator@2.0.0-dev.3.10; \
	else echo "node/npm not found: the glTF validator tests will be skipped"; fi

demo: $(BUILT)
	$(VENV)/bin/handhold demo --out out/demo

test-rust: $(DEPS)
	@cargo fmt --version >/dev/null 2>&1 || rustup component add rustfmt
	cargo fmt --all --check
	cargo test -p handhold-core --release -q
	cargo clippy --workspace --all-targets -q -- -D warnings

lint: $(BUILT)
	$(VENV)/bin/ruff check python tests bench examples
	$(VENV)/bin/mypy

pytest: $(BUILT) $(GLTF_VALIDATOR)
	$(VENV)/bin/pytest -q -m "not slow"

test: test-rust lint pytest

bench: $(BUILT)
	$(PY) bench/psb_eval.py
	$(PY) bench/plumber_speed.py

FUZZ_SECONDS ?= 1200
fuzz: $(BUILT)
	$(PY) tests/fuzz/campaign.py --budget $(FUZZ_SECONDS)

clean:
	rm -rf target $(VENV) out python/handhold/_core*.so
