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
# pip with retries: a download cut off part-way (the 150 MB warp-lang wheel is the largest) is
# resumed, and the whole install is tried up to three times before setup fails.
PIP_INSTALL = for try in 1 2 3; do \
	  $(BIN)/pip install -q --retries 10 --timeout 60 $(1) && break; \
	  [ $$try = 3 ] && exit 1; echo "pip install failed (try $$try of 3), retrying in 30 s"; sleep 30; \
	done
RESUME := --resume-retries 30
PACKAGE := -e '.[train,dev,ray,warp]'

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
	@$(call PIP_INSTALL,--upgrade pip)
	@$(call PIP_INSTALL,$(RESUME) -c requirements.lock $(TORCH))
	@$(call PIP_INSTALL,$(RESUME) -c requirements.lock $(PACKAGE))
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
