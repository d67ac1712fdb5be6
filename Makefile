# Two entry points (README): `make demo` and `make test`. Both set up .venv first.
VENV ?= .venv
PYTHON ?= python3
DEMO_INPUT ?= sample_logs/parking_lot.mcap

.PHONY: setup demo test bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml tools/setup.sh
	VENV=$(VENV) PYTHON=$(PYTHON) sh tools/setup.sh
	touch $@

demo: setup
	$(VENV)/bin/hexpath plan $(DEMO_INPUT) -o hexpath-out --png --force

test: setup
	$(VENV)/bin/python -m pytest

bench: setup
	$(VENV)/bin/python -m tools.bench

clean:
	rm -rf $(VENV) hexpath-out build dist *.egg-info
