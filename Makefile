# Two commands do everything on a fresh machine:
#   make demo   -- runs `jaxshade demo` (bootstraps .venv on first use)
#   make test   -- runs the test suite and the docs' examples (bootstraps .venv on first use),
#                  in TEST_WORKERS processes: everything but the `long` tests
#   make test-fast -- the quick tier, `pytest -m "not slow"`: every module lightly (about 3.5 minutes)
#   make test-long -- the `long` tests alone (campaigns, large images, peer tools)
#   make docs   -- the documentation site, `mkdocs build --strict` (into site/)
PYTHON ?= python3
VENV   ?= .venv
# pytest-xdist processes; whole test files go to one process (--dist loadfile), so module
# fixtures compile once and each file's tests run in order, as in a serial run
TEST_WORKERS ?= 2
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast test-long docs lint venv clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev,docs]'
	@# an editable install compiles no bytecode (pip does for the other packages), and with
	@# PYTHONDONTWRITEBYTECODE set no run writes it: every command would compile jaxshade's
	@# source again (0.15-0.2 s of a warm `render --path jax`)
	$(BIN)/python -m compileall -q jaxshade
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/jaxshade demo

test: $(STAMP)
	$(BIN)/ruff check .
	@# pytest exits 5 when it selects no test: that is not a failure of the suite.
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=25; rc=$$?; if [ $$rc -eq 5 ]; then rc=0; fi; exit $$rc

test-fast: $(STAMP)
	$(BIN)/ruff check .
	JAXSHADE_FUZZ_EXAMPLES=10 $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile \
	  -m "not slow"; \
	  rc=$$?; if [ $$rc -eq 5 ]; then rc=0; fi; exit $$rc

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m long; \
	  rc=$$?; if [ $$rc -eq 5 ]; then rc=0; fi; exit $$rc

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) jaxshade-demo site .pytest_cache .ruff_cache
