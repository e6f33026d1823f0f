# mricath — make demo (main pipeline on the sample data), make test, make bench.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test suite-timing demo bench sample-data paper example contact clean identify-coverage compare-coverage

setup: $(STAMP)

# the venv's pip: the newest, put there by this Python's own pip where it has one (the venv's bundled pip is not
# installed only to be replaced), else bundled and upgraded. Then the bytecode pip would write, and mricath's own
# (where the environment says not to write bytecode, each process would compile the source again), compiled on
# every core instead of one, leaving out what the tests and the tool never import (the packages' test folders, pip
# and setuptools, pygments' lexers); as with pip, a file that does not compile is left to import time.
$(STAMP): pyproject.toml
	$(PY) -m venv --without-pip $(VENV)
	$(PY) -m pip --python $(BIN)/python install -q --upgrade pip 2>/dev/null || \
	  { $(BIN)/python -m ensurepip >/dev/null && $(BIN)/python -m pip install -q --upgrade pip; }
	$(BIN)/pip install -q --no-compile -e '.[test]'
	$(BIN)/python -m compileall -qq -j 0 \
	  -x '/tests?/|/site-packages/(pip|setuptools|pkg_resources|_distutils_hack)/|/pygments/lexers/' $(VENV)/lib mricath_cli \
	  || true
	touch $(STAMP)

test: setup
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest -n auto --dist loadgroup --durations=15

# where make test's time goes (issue 23; tools/suite_timing.py): the warm-up before the session and each test's CPU.
# Run it on a fresh clone (make test's own run fills the numba cache the warm-up would compile).
suite-timing: setup
	$(BIN)/python -m pytest -n auto --dist loadgroup -p no:cacheprovider -p tools.suite_timing

bench: setup
	$(BIN)/python -m mricath_cli.bench

include pipelines/demo.mk
include pipelines/sample_data.mk
include pipelines/sweep.mk
include pipelines/example.mk
include pipelines/contact.mk
include pipelines/control.mk

clean:
	rm -rf build/ .pytest_cache

# identify (issues 16, 28): coverage of the 95 % intervals over the full pipeline, synth → reconstruct → identify
# over MRICATH_COVERAGE_SEEDS (16) seeds with the sensor noise varied (cases cached in build/identify-coverage;
# about 1–3 min per case to build), and the iid study (40 noisy repetitions) as a second row. Slow.
identify-coverage: setup
	MRICATH_SLOW=1 $(BIN)/python -m pytest tests/test_identify_coverage.py -q -s
# compare (issue 28): rankings under a true null and the exact model's interval, on the same pipeline cases
compare-coverage: setup
	MRICATH_SLOW=1 $(BIN)/python -m pytest tests/test_compare_uncertainty.py -q -s -k pipeline
