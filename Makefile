PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
SEED ?= 0
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test wheel-check demo lint docs bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# torch first: a bare `torch` requirement would otherwise pull a multi-GB CUDA build.
$(STAMP): $(BIN)/python setup.cfg pyproject.toml
	$(BIN)/pip install --quiet "$(TORCH)"
	$(BIN)/pip install --quiet -e ".[all,test,docs]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP) wheel-check
	$(BIN)/python -m pytest -q

# The package alone: build the wheel, install it (no extras) in a clean venv, and from a temporary
# folder outside the source tree collect a tiny maze dataset and train on it with the cpu preset
# (setuptools' build/ folder first removed: it would ship modules deleted since).
wheel-check: $(BIN)/python
	tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && set -e && \
	rm -rf build && \
	$(BIN)/pip wheel . --no-deps --quiet -w "$$tmp/dist" && \
	$(PYTHON) -m venv "$$tmp/venv" && \
	"$$tmp/venv/bin/pip" install --quiet --no-compile "$(TORCH)" && \
	"$$tmp/venv/bin/pip" install --quiet --no-compile "$$tmp"/dist/sb3_sc-*.whl && \
	cd "$$tmp" && \
	venv/bin/sb3-sc collect --env SC/point_mass_maze-v0 --steps 2000 --policy ou --out data && \
	venv/bin/sb3-sc train --env SC/point_mass_maze-v0 --preset cpu --dataset data --steps 50 --out run && \
	test -f run/model.zip

demo: $(STAMP)
	$(BIN)/python -m sb3_sc demo --seed $(SEED)

lint: $(STAMP)
	$(BIN)/ruff check sb3_sc envs tests benchmarks
	$(BIN)/mypy sb3_sc envs

# the docs site (docs/, Sphinx + MyST): warnings are errors
docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

bench: $(STAMP)
	$(BIN)/python benchmarks/speed/data_throughput.py --seed $(SEED)

clean:
	rm -rf $(VENV) build *.egg-info
