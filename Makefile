VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test bench suite speed report browser clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# One pytest worker per CPU (pytest-xdist); a plain `pytest` runs in one process.
test: setup
	$(PY) -m pytest -q -n auto

bench: setup
	$(VENV)/bin/groundmap bench

suite: setup
	$(VENV)/bin/groundmap bench --suite bench/suite.toml --out results/suite

# The results site of the committed runs, and a picture of its index (needs chromium: make browser).
report: setup
	$(VENV)/bin/groundmap report results/default results/suite results/tracking --out results/site \
		--screenshot results/site/screenshot.png --quiet

# Headless Chromium from the system's packages, for the browser test of the site and make report.
# (apt-get through sudo when not root.)
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
browser:
	command -v chromium >/dev/null 2>&1 || { $(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq chromium; }

speed: setup
	$(VENV)/bin/groundmap speed
	$(PY) -m pytest -q tests/benchmarks --benchmark-enable

clean:
	rm -rf $(VENV) data/default
