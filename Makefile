# Quick start: `make demo` (the paper study) and `make test` (lint + tests).
# Both create or reuse the local virtual environment .venv. The tests run on every core
# (pytest-xdist), one test file per worker so that a file's fixtures are made once.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
OUT ?= pkmdyn-paper-study

.PHONY: demo test chromium bench clean clean-numba-cache

$(BIN)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/pkmdyn paper --out $(OUT)

test: $(BIN)/.installed chromium
	$(BIN)/ruff check src tests bench examples
	$(BIN)/python -m pytest -q -n auto --dist loadfile

# Chromium for the report's browser test only (tests/test_report.py loads interactive.html in
# headless Chromium and skips, with the reason, where it is absent). Installs Debian's chromium
# (about 350 MB) with apt-get when missing; where it cannot (not root, no apt-get, no mirror
# reachable) it prints one line saying why and that the test will skip, and succeeds: the
# tests still run. `make test BROWSER_TEST=no` never installs it.
BROWSER_TEST ?= yes
APT_GET ?= apt-get
APT_OPTS := -qq -o Acquire::Retries=0 -o Acquire::http::Timeout=20
CHROMIUM_LOG := $(or $(TMPDIR),/tmp)/pkmdyn-chromium-install.log
SKIP := the report's browser test will skip
chromium:
	@if command -v chromium >/dev/null || command -v chromium-browser >/dev/null; then \
	  echo "chromium: $$(command -v chromium || command -v chromium-browser)"; \
	elif [ "$(BROWSER_TEST)" = no ]; then \
	  echo "chromium: not installed (BROWSER_TEST=no): $(SKIP)"; \
	elif [ "$$(id -u)" != 0 ]; then \
	  echo "chromium: not installed, and apt-get needs root (run 'sudo make chromium'): $(SKIP)"; \
	elif ! command -v $(APT_GET) >/dev/null; then \
	  echo "chromium: not installed, and no $(APT_GET) on this system: $(SKIP)"; \
	elif ! { $(APT_GET) update $(APT_OPTS) && \
	         $(APT_GET) install -y $(APT_OPTS) chromium; } >$(CHROMIUM_LOG) 2>&1; then \
	  echo "chromium: $(APT_GET) could not install it ($$(tail -n 1 $(CHROMIUM_LOG)); log: \
	$(CHROMIUM_LOG)): $(SKIP)"; \
	else \
	  echo "chromium: installed $$(command -v chromium) with $(APT_GET)"; \
	fi

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_dynamics.py
	$(BIN)/python bench/bench_backends.py
	$(BIN)/python bench/bench_simulate.py
	$(BIN)/python bench/bench_mujoco.py
# Pinocchio anchor (pin from PyPI, not a dependency): skips with the reason if absent
	$(BIN)/python -c 'import pinocchio' 2>/dev/null || $(BIN)/python -m pip install --quiet pin || true
	$(BIN)/python bench/bench_pinocchio.py

# numba's disk cache lives in a folder named after a hash of every kernel source
# (src/pkmdyn/_jit.py), so an edit never loads stale code; this removes the old folders
clean-numba-cache:
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete
	rm -rf "$${PKMDYN_NUMBA_CACHE:-$${XDG_CACHE_HOME:-$$HOME/.cache}/pkmdyn}"

clean: clean-numba-cache
	rm -rf $(VENV) $(OUT) .pytest_cache
