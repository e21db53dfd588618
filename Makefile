# Two entry points for a fresh machine (see README): `make study` and `make test`.
# Both create the virtual environment .venv and install the project into it on first use.
PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: study test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[test]'
	touch $(STAMP)

study: $(STAMP)
	$(VENV)/bin/sitl study --out runs/sec4

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_fly.py

clean:
	rm -rf $(VENV) runs
