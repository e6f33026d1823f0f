# mricath — make demo (main pipeline on the sample data), make test, make bench.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test demo bench sample-data paper example contact clean identify-coverage

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

test: setup
	$(BIN)/python -m pytest -n auto --durations=15

bench: setup
	$(BIN)/python -m mricath_cli.bench

include pipelines/demo.mk
include pipelines/sample_data.mk
include pipelines/sweep.mk
include pipelines/example.mk
include pipelines/contact.mk

clean:
	rm -rf build/ .pytest_cache

# identify (issue 16): coverage of the 95 % intervals over 40 seeded noisy repetitions (about 3 min)
identify-coverage: setup
	MRICATH_SLOW=1 $(BIN)/python -m pytest tests/test_identify_coverage.py -q -s
