# phri: the README's two commands, `make demo` and `make test`, do all the set-up.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.phri-installed

.PHONY: demo test bench lint venv clean browser fuzz fuzz-pack mutation contract docs

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,dask,docs]'
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/phri demo --out reports/demo --force

# The report's browser test needs headless Chromium (Debian's package). Install it
# where we can; where we cannot, the test skips and says why.
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    echo "installing chromium for the report's browser test" && \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) \
	      >/dev/null 2>&1; } || echo "chromium not available: the browser test will be skipped"

# make test runs the whole of make lint (ruff and mypy strict) and the dependency
# contract (tests/test_architecture.py: layers one way, no circle, no private import
# across packages), so CI checks them.  The tests run in parallel (pytest-xdist, one
# worker per core); --dist loadfile keeps each file's tests on one worker, so a module's
# shared fixture (a simulated trial) is built once.  `make test PYTEST_ARGS=-n0` runs
# them in one process.
# One BLAS/OpenMP thread per worker: the workers already fill the cores, and BLAS's own
# threads on top of them contend (tests/estimation with -n 2 on this 2-core machine:
# 75.5 s wall, 127 s user with the default threads; 64.4 s, 89 s with one).
PYTEST_ARGS ?= -n auto --dist loadfile
TEST_THREADS ?= 1
test: $(STAMP) browser lint contract
	OMP_NUM_THREADS=$(TEST_THREADS) OPENBLAS_NUM_THREADS=$(TEST_THREADS) MKL_NUM_THREADS=$(TEST_THREADS) \
	  $(PY) -m pytest -q $(PYTEST_ARGS)

# The documentation site in build/site: the guides of docs/, the API reference from the
# numpydoc docstrings, the CLI reference from the typer app; --strict: a warning fails it.
# (The example notebook runs in make test: tests/test_notebook.py.)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet

contract: $(STAMP)
	$(PY) -m pytest -q tests/test_architecture.py

# Mutation testing (mutmut) of the physics and statistics core, module by module, each
# against its own tests (tools/mutation.py has the test map), under nice -n 19.  Not
# part of `make test`: a full run takes hours on a loaded 2-core machine.  Pick modules
# with `make mutation MUTATION_TARGETS="dynamics frames"`; results are cached in
# build/mutation/.
MUTATION_TARGETS ?=
mutation: $(STAMP)
	$(PY) tools/mutation.py $(MUTATION_TARGETS)

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# Coverage-guided fuzzing of every reader and the config (tests/fuzz/README.md):
# FUZZ_SECONDS split evenly over the targets; crashes land in .fuzz/crashes/TARGET/.
FUZZ_SECONDS ?= 1800
fuzz: $(STAMP)
	@$(PY) -c "import atheris" 2>/dev/null || $(PY) -m pip install -q -e '.[fuzz]'
	$(PY) tests/fuzz/fuzz_readers.py all --seconds $(FUZZ_SECONDS) --work .fuzz

# The grown corpus minimised (libFuzzer -merge=1) into tests/fuzz/corpus.tar.xz, which
# `make test` replays (tests/fuzz/test_corpus_replay.py) and the next `make fuzz` starts from.
fuzz-pack: $(STAMP)
	@$(PY) -c "import atheris" 2>/dev/null || $(PY) -m pip install -q -e '.[fuzz]'
	$(PY) tests/fuzz/fuzz_readers.py pack --work .fuzz

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) build *.egg-info
