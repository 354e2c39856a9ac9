# The two commands of the README: `make reproduce` (the main job) and `make test`.
# Both do all setup on a fresh machine: virtual environment, install from pyproject, C core.
PYTHON ?= python3
comma  := ,
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

LOCK   := requirements/lock.txt
EXTRAS := test,control,bench

.PHONY: test lint reproduce report-pdf venv embedded clean bench lock check-fresh numba-cache

# The environment comes from the lock (every package pinned, with hashes), so every machine tests the same
# versions; pyproject.toml keeps the compatible ranges a user's `pip install pneutune` resolves. The editable
# install adds only pneutune itself (--no-deps) and compiles its C libraries into src/pneutune/_lib (setup.py).
# Reinstalled when the lock or the metadata's sources change (the version is read from src/pneutune/__init__.py).
$(STAMP): $(LOCK) pyproject.toml setup.py src/pneutune/__init__.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --require-hashes -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

# Regenerate the lock from pyproject.toml's ranges (the newest versions they allow today, for Python 3.11 and
# later: --universal writes markers where versions differ). uv resolves; pip installs from the result.
lock: venv
	$(BIN)/pip install --quiet 'uv>=0.5,<1'
	$(BIN)/uv pip compile pyproject.toml $(foreach e,$(subst $(comma), ,$(EXTRAS)),--extra $(e)) \
	    --universal --python-version 3.11 --generate-hashes --quiet -o $(LOCK)

# The newest versions the ranges allow, ignoring the lock, in a scratch venv: the fast tests (not slow, not
# browser). CI runs it, so a release inside a range that breaks us is seen the day it appears.
FRESH := .venv-fresh
check-fresh: embedded
	rm -rf $(FRESH)
	$(PYTHON) -m venv $(FRESH)
	$(FRESH)/bin/pip install --quiet --upgrade pip
	$(FRESH)/bin/pip install --quiet -e '.[test,control]'
	$(FRESH)/bin/pip list --format freeze | grep -iE '^(numpy|scipy|numba|pymodbus|dask|matplotlib)=='
	$(FRESH)/bin/python -m pytest -q -m 'not slow and not browser' -p no:cacheprovider

venv: $(STAMP)

# The C core: built and tested by the embedded Makefile when it exists.
embedded:
	@if [ -f embedded/Makefile ]; then $(MAKE) -C embedded all; fi

# The tooling gate (issue 13): ruff check and ruff format --check, mypy (pyproject's [tool.mypy]: strict on rig,
# control, ident, metrics, operating_point, names), gcc -fanalyzer on the C core. `make test` runs it first;
# .pre-commit-config.yaml runs the same Python checks on each commit.
LINT_PATHS := src tests benchmarks embedded/tools setup.py
lint: venv
	$(BIN)/ruff check $(LINT_PATHS)
	$(BIN)/ruff format --check $(LINT_PATHS)
	$(BIN)/mypy
	@if [ -f embedded/Makefile ]; then $(MAKE) -C embedded analyze; fi

# numba's on-disk cache (`cache=True`: __pycache__/<module>.<function>-<line>.pyXY.nbi, .nbc) is invalidated only
# by the source of the file that defines the cached function (numba's docs, "Cache invalidation": a change of a
# symbol defined in another file is not noticed). control/_kernels.py's kernels call control/friction_comp.py's (and seal_caution.py's)
# jitted functions, so an edit of friction_comp.py would leave _kernels' cached machine code stale. NUMBA_DEPS
# lists, per module with cached kernels, the modules whose jitted functions they call (a test holds it to the
# imports); `make numba-cache` deletes a module's cache files when one of them is newer than any of its files
# (the cache clearing numba's docs describe), and `make test` runs it first. Without make, after editing a callee:
# `rm src/pneutune/control/__pycache__/_kernels.*.nb?` (with NUMBA_CACHE_DIR set, the same files under it).
NUMBA_DEPS := src/pneutune/control/_kernels.py:src/pneutune/control/friction_comp.py,src/pneutune/control/seal_caution.py
numba-cache:
	@for entry in $(NUMBA_DEPS); do \
	  mod=$${entry%%:*}; cache=$$(dirname $$mod)/__pycache__; stem=$$(basename $$mod .py); \
	  for dep in $$(echo $${entry#*:} | tr ',' ' '); do \
	    for f in $$cache/$$stem.*.nbi $$cache/$$stem.*.nbc; do \
	      if [ -f "$$f" ] && [ "$$dep" -nt "$$f" ]; then \
	        echo "numba-cache: $$dep is newer than $$stem's numba cache: cleared"; \
	        rm -f $$cache/$$stem.*.nbi $$cache/$$stem.*.nbc; continue 3; fi; \
	    done; \
	  done; \
	done

# The Cortex-M4F build and its QEMU runs (issue 28) where the toolchain and QEMU are installed (.ci/run installs
# them); without them a message says so, and tests/embedded/test_target_m4.py fails in CI (PNEUTUNE_REQUIRE_C=1).
test: venv embedded lint numba-cache
	@if [ -f embedded/Makefile ]; then $(MAKE) -C embedded check; fi
	@if [ -f embedded/Makefile ]; then \
	  if $(MAKE) -s -C embedded tools-m4 >/dev/null 2>&1; then $(MAKE) -C embedded check-m4; \
	  else echo "make test: no Cortex-M4 toolchain or QEMU, check-m4 not run (apt-get install gcc-arm-none-eabi" \
	    "libnewlib-arm-none-eabi qemu-system-arm)"; fi; fi
	$(BIN)/python -m pytest -q --durations=10

reproduce: venv embedded
	$(BIN)/pneutune reproduce --out report

# Benchmarks print ratios against goals (not asserted); controller_step.py also runs
# controller_step_c.py, the C core's line.
bench: venv embedded
	for b in rig_speed closed_loop controller_step loop_timing reproduce_time sweep_scaling fmu_speed; do \
	    echo "== benchmarks/$$b.py"; $(BIN)/python benchmarks/$$b.py || exit 1; done

clean:
	rm -rf $(VENV) $(FRESH) report build dist src/*.egg-info src/pneutune/_lib
	@if [ -f embedded/Makefile ]; then $(MAKE) -C embedded clean; fi

# The report as a PDF a reviewer prints (its print stylesheet, the 200 dpi figures) through headless Chromium
# (Debian's /usr/bin/chromium; Playwright from the test extra): report/report.pdf from `make reproduce`'s report.
report-pdf: venv
	$(BIN)/python -m pneutune.report.pdf report/index.html --out report/report.pdf
