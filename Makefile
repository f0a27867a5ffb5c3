# Two commands on a fresh clone:
#   make demo   set up the environment, then identify the paper's arm from a bundled log
#   make test   set up the environment, then run the test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: setup demo test lint bench clean constraints

# compileall: the bytecode of the editable sources, written even under PYTHONDONTWRITEBYTECODE
# (each command saves 0.1 s of compiling them); ident compile: the kernels ahead of time
# constraints.txt pins every package of the environment (make constraints refreshes it), so two
# installs a month apart are the same program
$(BIN)/ident: pyproject.toml setup.py constraints.txt
	$(PYTHON) -m venv $(VENV)
	PIP_CONSTRAINT=constraints.txt $(BIN)/pip install --quiet --upgrade pip
	PIP_CONSTRAINT=constraints.txt $(BIN)/pip install --quiet -e '.[dev]'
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

# the newest versions the dependency ranges of pyproject.toml allow, resolved in a scratch
# environment and pinned into constraints.txt; commit the result after `make test` passes
constraints:
	rm -rf .constraints-venv
	$(PYTHON) -m venv .constraints-venv
	.constraints-venv/bin/pip install --quiet --upgrade pip
	.constraints-venv/bin/pip install --quiet '.[dev]'
	{ echo "# pip constraints: every package of ident's environment (make constraints refreshes it)"; \
	  .constraints-venv/bin/pip freeze --all --exclude-editable | grep -v '^ident[= @]'; } > constraints.txt
	rm -rf .constraints-venv

clean:
	rm -rf $(VENV) demo-out
