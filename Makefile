VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test bench speed clean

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

speed: setup
	$(VENV)/bin/groundmap speed
	$(PY) -m pytest -q tests/benchmarks --benchmark-enable

clean:
	rm -rf $(VENV) data/default
