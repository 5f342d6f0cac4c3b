PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
SEED ?= 0
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test demo lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# torch first: a bare `torch` requirement would otherwise pull a multi-GB CUDA build.
$(STAMP): $(BIN)/python setup.cfg pyproject.toml
	$(BIN)/pip install --quiet "$(TORCH)"
	$(BIN)/pip install --quiet -e ".[all,test]"
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -m "not expensive" -q

demo: $(STAMP)
	$(BIN)/python -m sb3_sc demo --seed $(SEED)

lint: $(STAMP)
	$(BIN)/ruff check sb3_sc envs tests benchmarks
	$(BIN)/mypy sb3_sc envs

bench: $(STAMP)
	$(BIN)/python benchmarks/data_throughput.py --seed $(SEED)

clean:
	rm -rf $(VENV) build *.egg-info
