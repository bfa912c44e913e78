# BinWalker quick start: `make demo` runs the main job, `make test` runs the tests.
# Both set themselves up on first use: system GL libraries for headless rendering, a virtual
# environment in .venv with the package and its dependencies.
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# torch/torchvision pair that works with ultralytics on these machines (taken from local disk).
TORCH := torch==2.14.1 torchvision==0.29.1
export MUJOCO_GL ?= egl

.PHONY: setup sysdeps demo test test-slow lint format clean

setup: sysdeps $(STAMP)

sysdeps:
	@if ! ldconfig -p | grep -q libEGL_mesa || ! ldconfig -p | grep -q libOSMesa; then \
	  echo "installing system GL libraries (libegl1, libgl1-mesa-dri, libosmesa6)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libegl1 libgl1-mesa-dri libegl-mesa0 libosmesa6 >/dev/null; \
	fi

# requirements.lock pins every package to the version the tests and figures were run with.
$(STAMP): pyproject.toml requirements.lock
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c requirements.lock $(TORCH)
	$(BIN)/pip install -q -c requirements.lock -e '.[train,dev,ray,warp]'
	@touch $(STAMP)

demo: setup
	$(BIN)/binwalker demo

test: setup
	$(BIN)/python -m pytest -q

test-slow: setup
	$(BIN)/python -m pytest -q -m slow

lint: setup
	$(BIN)/ruff check src tests tools
	$(BIN)/ruff format --check src tests tools
	$(BIN)/python tools/check_process_words.py

format: setup
	$(BIN)/ruff format src tests tools

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
