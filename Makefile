VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test bench suite speed clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: setup
	$(PY) -m pytest -q

bench: setup
	$(VENV)/bin/groundmap bench

suite: setup
	$(VENV)/bin/groundmap bench --suite bench/suite.toml --out results/suite

speed: setup
	$(VENV)/bin/groundmap speed
	$(PY) -m pytest -q tests/benchmarks --benchmark-enable

clean:
	rm -rf $(VENV) data/default
