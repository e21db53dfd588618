# Two entry points for a fresh machine (see README): `make study` and `make test`.
# Both create the virtual environment .venv and install the project into it on first use.
PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: study flight test bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[test]'
	touch $(STAMP)

study: $(STAMP)
	$(VENV)/bin/sitl study --out runs/sec4

flight: $(STAMP)
	$(VENV)/bin/sitl study --study sec5 --out runs/sec5
	$(VENV)/bin/sitl study --study link_robustness --out runs/link_robustness --no-figures

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_fly.py
	$(VENV)/bin/python benchmarks/bench_mavlink.py --realtime-s 60

clean:
	rm -rf $(VENV) runs
