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
# The design tool's page (web/: TypeScript + three.js, built by vite into the package).
WEB_DEPS  := web/node_modules/.handhold-npm
WEB_BUILT := python/handhold/server/static/index.html
WEB_SRC   := $(shell find web/src -type f) web/index.html web/vite.config.ts web/tsconfig.json web/package.json

.PHONY: help setup build web test-web browser blender demo test test-rust lint pytest bench fuzz clean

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
	    matplotlib tqdm lxml lxml-stubs rtree charset-normalizer "lupa>=2.2" "distributed>=2024.1" pytest hypothesis ruff mypy \
	    starlette uvicorn httpx2 playwright ikpy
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

# npm ci installs exactly web/package-lock.json.
$(WEB_DEPS): web/package-lock.json
	@command -v npm >/dev/null || { echo "npm not found: install Node.js 20.19+ (vite builds the design tool's page)"; exit 1; }
	cd web && npm ci --no-audit --no-fund --silent
	touch $@

$(WEB_BUILT): $(WEB_DEPS) $(WEB_SRC)
	cd web && npm run -s build

web: $(WEB_BUILT)

# Type check, lint and unit tests of the TypeScript.
test-web: $(WEB_DEPS)
	cd web && npx tsc --noEmit && npx eslint . && npx vitest run

# The end-to-end tests drive Debian's chromium with Playwright; installed when missing.
browser:
	@command -v chromium >/dev/null || { \
	    if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	        apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; \
	    else echo "chromium not found (apt-get install chromium as root): the browser tests will be skipped"; fi; }

# The Blender import test runs Debian's blender headless (-b); installed when missing
# (about 230 MB, under 3 minutes; its glTF importer needs numpy).
blender:
	@command -v blender >/dev/null || { \
	    if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	        apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends blender python3-numpy; \
	    else echo "blender not found (apt-get install blender as root): the Blender test will be skipped"; fi; }

demo: $(BUILT) $(WEB_BUILT)
	$(VENV)/bin/handhold demo --out out/demo
	@echo "open the demo mug in the design tool:  $(VENV)/bin/handhold design examples/mug/mug.xml"

test-rust: $(DEPS)
	@cargo fmt --version >/dev/null 2>&1 || rustup component add rustfmt
	cargo fmt --all --check
	cargo test -p handhold-core --release -q
	cargo clippy --workspace --all-targets -q -- -D warnings

lint: $(BUILT)
	$(VENV)/bin/ruff check python tests bench examples
	$(VENV)/bin/mypy
	$(PY) -m mypy.stubtest handhold._core

pytest: $(BUILT) $(GLTF_VALIDATOR) $(WEB_BUILT) browser blender
	$(VENV)/bin/pytest -q

test: test-rust lint test-web pytest

bench: $(BUILT)
	$(PY) bench/psb_eval.py
	$(PY) bench/plumber_speed.py

FUZZ_SECONDS ?= 1200
fuzz: $(BUILT)
	$(PY) tests/fuzz/campaign.py --budget $(FUZZ_SECONDS)

clean:
	rm -rf target $(VENV) out python/handhold/_core*.so web/node_modules python/handhold/server/static
