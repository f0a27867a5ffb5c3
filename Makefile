# Two commands on a fresh clone:
#   make demo   set up the environment, then identify the paper's arm from a bundled log
#   make test   set up the environment, then run the test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: setup demo test lint bench clean

# compileall: the bytecode of the editable sources, written even under PYTHONDONTWRITEBYTECODE
# (each command saves 0.1 s of compiling them); ident compile: the kernels ahead of time
$(BIN)/ident: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	$(BIN)/python -m compileall -q ident service/ident_service > /dev/null
	$(BIN)/ident compile || echo "no ahead-of-time kernels: they run JIT-compiled by numba"
	touch $(BIN)/ident

setup: $(BIN)/ident

demo: setup
	$(BIN)/ident identify datasets/logs/planar3_excitation.mcap --robot planar3 \
		--validate datasets/logs/planar3_excitation.csv --true-params nominal \
		--out demo-out/estimate.json --report demo-out/report

test: setup
	$(BIN)/python -m pytest -n 2 -q

lint: setup
	$(BIN)/ruff check ident service tests benchmarks

bench: setup
	for b in benchmarks/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) demo-out
