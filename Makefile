# bedsim: every target installs what it needs, so any of them works first on a fresh clone.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache

BEDSIM := $(VENV)/bin/bedsim
SERIES := runs/series
WORKERS ?= 2
# test processes: most of a fresh suite's time is compiling the scenes' steps, one core each
TEST_WORKERS ?= 2

.PHONY: setup lock test bench demo validate validate-small step-study clean

setup: $(STAMP)

# the versions in constraints.txt, so that a fresh machine runs what the suite and the
# published figures were made with
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test,plot]'
	touch $(STAMP)

# constraints.txt anew: the newest versions pyproject.toml allows, installed into a
# scratch environment and frozen (then run make test and make bench before committing)
lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet --upgrade pip
	.venv-lock/bin/python -m pip install --quiet '.[test,plot]'
	{ sed -n '1,2p' constraints.txt; .venv-lock/bin/python -m pip freeze --exclude-editable | grep -v '^bedsim'; } > constraints.new
	mv constraints.new constraints.txt
	rm -rf .venv-lock

test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

bench: $(STAMP)
	$(PY) -m bedsim.bench
	$(PY) -m bedsim.bench_contacts
	$(PY) -m bedsim.bench_transport
	$(PY) -m bedsim.bench_profile
	$(PY) -m bedsim.bench_yade
	$(PY) -m bedsim.bench_series configs/fig10.toml --workers $(WORKERS)
	$(PY) -m bedsim.bench_cold_start

demo: $(STAMP)
	$(BEDSIM) run configs/demo.toml --out runs/demo --overwrite

# The paper's figures 6-12 over its 50,000-grain bed and two more beds: the three figure
# sweeps (a killed one resumes where it stopped), their table, the plots and the report
# under docs/. The step study is make step-study.
validate: $(STAMP)
	$(BEDSIM) sweep configs/fig10.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/fig11.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/fig12.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) collect $(SERIES)/fig10 $(SERIES)/fig11 $(SERIES)/fig12 \
	    --strict --overwrite \
	    -o $(SERIES)/series.nc --csv docs/series.csv
	$(BEDSIM) plot transport $(SERIES)/series.nc --beside docs/series_previous.csv \
	    --beside-label "previous defaults (eq. 2.2 as printed)" -o docs/fig10.png --overwrite
	$(BEDSIM) plot sensitivity $(SERIES)/series.nc --by restitution -o docs/fig11.png --overwrite
	$(BEDSIM) plot sensitivity $(SERIES)/series.nc --by shelter_length -o docs/fig12.png --overwrite
	$(BEDSIM) plot timeseries $$($(BEDSIM) sweep configs/fig10.toml --dry-run | $(PY) -c \
	    'import json, sys; print(next(r["out_dir"] for r in map(json.loads, sys.stdin) if r["tau_star"] == 0.15 and r["bed_seed"] == 20040615))') \
	    -o docs/fig6-7.png --overwrite
	$(BEDSIM) plot bed $$($(BEDSIM) settle configs/paper_bed.toml) --title "The paper's bed at rest (50,000 grains, seed 20040615), by exposure" \
	    -o docs/fig8.png --overwrite
	$(BEDSIM) run configs/saltation.toml --out runs/saltation --overwrite > /dev/null
	$(BEDSIM) plot trajectory runs/saltation --until 1.5 -o docs/fig9.png --overwrite
	$(BEDSIM) report $(SERIES)/series.nc -o docs/series.md --overwrite

# Figures 10-12 with the defaults over three 100 x 100 mm beds (configs/small/, 20 s a
# run; minutes, not hours), figure 10 under eq. 2.2 as printed drawn beside: the
# table, the plots and the report under docs/.
SMALL := runs/small
validate-small: $(STAMP)
	$(BEDSIM) sweep configs/small/fig10.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/small/fig11.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/small/fig12.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/small/fig10_heald2004.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) collect $(SMALL)/fig10 $(SMALL)/fig11 $(SMALL)/fig12 --strict --overwrite \
	    -o $(SMALL)/series.nc --csv docs/series_small.csv
	$(BEDSIM) collect $(SMALL)/fig10_heald2004 --strict --overwrite \
	    -o $(SMALL)/series_heald2004.nc --csv docs/series_small_heald2004.csv
	$(BEDSIM) plot transport $(SMALL)/series.nc --beside $(SMALL)/series_heald2004.nc \
	    --beside-label "heald2004 (eq. 2.2 as printed)" -o docs/fig10_small.png --overwrite
	$(BEDSIM) plot sensitivity $(SMALL)/series.nc --by restitution --bed-seed 7 --bed-seed 8 --bed-seed 9 \
	    -o docs/fig11_small.png --overwrite
	$(BEDSIM) plot sensitivity $(SMALL)/series.nc --by shelter_length --bed-seed 7 --bed-seed 8 --bed-seed 9 \
	    -o docs/fig12_small.png --overwrite
	$(BEDSIM) report $(SMALL)/series.nc --bed-seed 7 --bed-seed 8 --bed-seed 9 -o docs/series_small.md --overwrite

# The step study: phi at 0.5 ms against the default 2 ms step over figure 10's three
# beds and fourteen more (step.toml, step_beds.toml, step_beds_02.toml; many hours on 2
# cores), paired bed by bed with figure 10's runs (its sweep only resumes when done),
# collected into its own table and reported in docs/step-study.md.
step-study: $(STAMP)
	$(BEDSIM) sweep configs/fig10.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/step.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/step_beds.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) sweep configs/step_beds_02.toml --workers $(WORKERS) > /dev/null
	$(BEDSIM) collect $(SERIES)/fig10 $(SERIES)/step $(SERIES)/step_beds $(SERIES)/step_beds_02 \
	    --strict --overwrite \
	    -o $(SERIES)/step-series.nc --csv docs/step-series.csv
	$(BEDSIM) report $(SERIES)/step-series.nc -o docs/step-study.md --overwrite

clean:
	rm -rf $(VENV) .numba_cache .pytest_cache
