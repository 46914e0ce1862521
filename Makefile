# The two commands a user types are `make run` and `make test`; each sets up
# .venv and installs the project (building the C) when needed.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
SOURCES := pyproject.toml setup.py host/launcher/rpl firmware/_build.py plant/_build.py $(wildcard firmware/*.c firmware/*.h firmware/laws/*.c firmware/laws/*.h plant/*.c plant/*.h)
SANITIZE_DIR := build/sanitize

.PHONY: help run test test-fast dist-check bench lint sanitize clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-9s %s\n", $$1, $$2}'

$(STAMP): $(SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,dask]'
	touch $@

run: $(STAMP) ## set up, then the lab PC shell in ./lab (default lab files written there)
	$(BIN)/rpl shell --workdir lab

# both cores of the 2-core machines CI runs on (pytest-xdist; worksteal: the long
# identification tests do not hold up the rest); 2, not auto: each worker may
# start processes of its own (sweeps, shells), and the machine has 2 cores
XDIST := -n 2 --dist worksteal

test: $(STAMP) lint sanitize ## set up, then the whole test suite (and the sanitizer run)
	$(BIN)/python -m pytest $(XDIST)

test-fast: $(STAMP) ## the suite without the slow tests
	$(BIN)/python -m pytest $(XDIST) -m "not slow" -q

DIST := build/dist
dist-check: $(STAMP) ## build the sdist, install it in a fresh venv, try it from outside the checkout
	rm -rf $(DIST) && mkdir -p $(DIST)
	$(BIN)/python -m build --sdist --outdir $(DIST) . > $(DIST)/build.log
	$(PYTHON) -m venv $(DIST)/venv
	$(DIST)/venv/bin/python -m pip install --quiet --upgrade pip
	$(DIST)/venv/bin/python -m pip install --quiet $(DIST)/*.tar.gz
	cd $$(mktemp -d) && $(CURDIR)/$(DIST)/venv/bin/python $(CURDIR)/.ci/dist_check.py

bench: $(STAMP) ## print the speed figures
	$(BIN)/python -m bench

lint: $(STAMP) ## ruff
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

sanitize: $(STAMP) ## the C under ASan + UBSan, against the reference
	mkdir -p $(SANITIZE_DIR)
	$(BIN)/python firmware/_build.py --sanitize --outdir $(SANITIZE_DIR) > $(SANITIZE_DIR).path
	SERVO_EXTENSION=$$(cat $(SANITIZE_DIR).path) \
	LD_PRELOAD=$$(gcc -print-file-name=libasan.so) \
	ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	$(BIN)/python -m pytest $(XDIST) -p no:cacheprovider -q tests/firmware

clean: ## remove the venv and build products
	rm -rf $(VENV) build build-cffi *.egg-info firmware/*.so .pytest_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
