# One-stop entry points. `make train` and `make test` create .venv and install on first use.
# TORCH_SPEC selects the torch build: the default is the CPU wheel (no multi-GB CUDA download);
# a GPU user runs e.g. `make install TORCH_SPEC="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu128"`.
PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
# `make train` runs the coupled 1D verification with our fast preset (minutes on 2 CPU cores);
# `make train TRAIN_ARGS="case=c4 experiment=c4_cpu"` or plain `python train.py ...` for anything else.
TRAIN_ARGS ?= experiment=sh1d_fast
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install train test test-slow stress stress-report bench report reference clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(TORCH_SPEC)
	$(PY) -m pip install --quiet -e ".[test]"
	mkdir -p outputs multirun
	touch $(STAMP)

train: install
	$(PY) train.py $(TRAIN_ARGS) $(ARGS)

test: install
	$(PY) -m pytest -m "not slow" -q $(ARGS)

test-slow: install
	$(PY) -m pytest -m "slow" -q $(ARGS)

stress: install
	$(PY) -m pytest tests/stress -m "stress" -q $(ARGS)

# the reference solver under stress at meaningful sizes: results/stress/reference_stress.csv (then `make report`)
stress-report: install
	$(PY) -m benchmarks.reference_stress $(ARGS)

bench: install
	$(PY) -m benchmarks.run $(ARGS)

# every results/<study>/report.md from its manifest.json and committed CSVs (no training); the calibration study's
# own report module too, where it exists
report: install
	$(PY) -m avalanche_pinn.studies.report $(ARGS)

reference: install
	$(PY) reference.py $(ARGS)

clean:
	rm -rf outputs multirun/*/ lightning_logs .pytest_cache
