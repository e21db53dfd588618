# Two entry points for a fresh machine (see README): `make study` and `make test`.
# Both create the virtual environment .venv and install the project into it on first use.
PY ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: study flight test docs bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[test,docs]'
	touch $(STAMP)

study: $(STAMP)
	$(VENV)/bin/sitl study --out runs/sec4

flight: $(STAMP)
	$(VENV)/bin/sitl study --study sec5 --out runs/sec5
	$(VENV)/bin/sitl study --study link_robustness --out runs/link_robustness --no-figures

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

# The documentation site (mkdocs.yml) into site/, warnings as errors; tests/test_docs.py builds it too
docs: $(STAMP)
	$(VENV)/bin/mkdocs build --strict --site-dir site

# The README figure set: Sec. 4 conditions over MAVLink (mav_check: sim_fault50's gusts, inertia
# error and 50 % fault at 5 s, ideal sensors) and the Sec. 5 flight tests, each flown with
# `sitl fly --mavlink`, then `fsa analyze` per flight and `fsa compare` per scenario into runs/figures.
FIG := runs/figures
FIG_RUNS := mav_check_indi mav_check_ndi nofault_indi nofault_ndi nofault_ndi_hg fault55_indi fault55_ndi fault55_ndi_vhg
.PHONY: figures
figures: $(STAMP)
	$(VENV)/bin/sitl fly --mavlink mav_check --gcs none --out $(FIG)/mav_check_indi
	$(VENV)/bin/sitl fly --mavlink mav_check --gcs none --controller ndi_smc --ks 150,90,5,12 --out $(FIG)/mav_check_ndi
	$(VENV)/bin/sitl fly --mavlink flight_nofault --gcs none --out $(FIG)/nofault_indi
	$(VENV)/bin/sitl fly --mavlink flight_nofault --gcs none --controller flight_ndi_smc --ks 20,20,1,1 --out $(FIG)/nofault_ndi
	$(VENV)/bin/sitl fly --mavlink flight_nofault --gcs none --controller flight_ndi_smc --out $(FIG)/nofault_ndi_hg
	$(VENV)/bin/sitl fly --mavlink flight_fault55 --gcs none --out $(FIG)/fault55_indi
	$(VENV)/bin/sitl fly --mavlink flight_fault55 --gcs none --controller flight_ndi_smc --ks 20,20,1,1 --out $(FIG)/fault55_ndi
	$(VENV)/bin/sitl fly --mavlink flight_fault55 --gcs none --controller flight_ndi_smc --ks 80,100,20,10 --out $(FIG)/fault55_ndi_vhg
	for r in $(FIG_RUNS); do $(VENV)/bin/fsa analyze $(FIG)/$$r/flightstack.tlog --out $(FIG)/$$r/analysis --quiet || exit 1; done
	$(VENV)/bin/fsa compare $(FIG)/mav_check_indi/flightstack.tlog $(FIG)/mav_check_ndi/flightstack.tlog \
		--labels INDI-SMC/SMDO,NDI-SMC/SMDO --out $(FIG)/sec4_fault50 --quiet
	$(VENV)/bin/fsa compare $(FIG)/nofault_indi/flightstack.tlog $(FIG)/nofault_ndi/flightstack.tlog \
		$(FIG)/nofault_ndi_hg/flightstack.tlog --labels INDI-S/S,NDI-S/S,NDI-S/S-HG --out $(FIG)/sec5_nofault --quiet
	$(VENV)/bin/fsa compare $(FIG)/fault55_indi/flightstack.tlog $(FIG)/fault55_ndi/flightstack.tlog \
		$(FIG)/fault55_ndi_vhg/flightstack.tlog --labels INDI-S/S,NDI-S/S,NDI-S/S-VHG --out $(FIG)/sec5_fault55 --quiet
	for r in $(FIG_RUNS); do echo "== $$r"; $(VENV)/bin/fsa gains $(FIG)/$$r/flightstack.tlog --quiet; done

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_fly.py
	$(VENV)/bin/python benchmarks/bench_mavlink.py --realtime-s 60
	$(VENV)/bin/python benchmarks/bench_mavlink.py --realtime-s 60 --gcs-full-rate
	$(VENV)/bin/python benchmarks/bench_analysis.py
	$(VENV)/bin/python benchmarks/bench_stalls.py

clean:
	rm -rf $(VENV) runs
