# thermokit — the two commands: `make demo` and `make test`.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
EXTRAS  ?= dev,mapping,node,onnx,flir,central,sar
STAMP   := $(VENV)/.thermokit-installed

.PHONY: demo test test-slow lint typecheck format bench clean system-deps

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Debian packages the extras and tests need, installed only when missing: libusb-1.0 (Open3D
# links it), PostgreSQL's server (tests start a throw-away cluster with initdb / pg_ctl),
# nats-server (the JetStream scale-out's tests start a 3-server cluster), chromium (the
# dashboard's and the map viewer's browser tests drive it with Playwright; `playwright
# install` cannot download browsers here).
system-deps:
	@if ! command -v nats-server >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing nats-server (the central's JetStream tests run a local cluster)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nats-server; \
	  else \
	    echo "nats-server is missing: run 'sudo apt-get install nats-server' (JetStream tests)"; \
	  fi; \
	fi
	@if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing postgresql (the central's tests run a throw-away cluster)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql; \
	  else \
	    echo "postgresql is missing: run 'sudo apt-get install postgresql' (tests of the central)"; \
	  fi; \
	fi
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing libusb-1.0-0 (needed by open3d)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0; \
	  else \
	    echo "libusb-1.0-0 is missing: run 'sudo apt-get install libusb-1.0-0' (needed by open3d)"; exit 1; \
	  fi; \
	fi
	@if ! command -v chromium >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing chromium (the dashboard's browser tests)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else \
	    echo "chromium is missing: run 'sudo apt-get install chromium' (dashboard browser tests)"; \
	  fi; \
	fi

$(STAMP): pyproject.toml requirements/no-deps.txt | $(BIN)/python
	$(MAKE) --no-print-directory system-deps
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	$(BIN)/python -m pip install --quiet --no-deps -r requirements/no-deps.txt
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/thermokit demo --out demo_out

# mypy checks the whole package ([tool.mypy] in pyproject.toml).
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/python -m pytest -n 2

test-slow: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m slow

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do m=$$(basename $$b .py); echo "== $$m"; $(BIN)/python -m benchmarks.$$m || exit 1; done

clean:
	rm -rf $(VENV) demo_out .pytest_cache .mypy_cache
