# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast test-slow bench lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	# The CPU build of torch first: a looser pin would pull a multi-GB CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/ccil demo

# The whole suite: what CI runs (.ci/run).
test: $(STAMP)
	$(VENV)/bin/pytest -q

# The inner loop: every test not marked slow (under a minute).
test-fast: $(STAMP)
	$(VENV)/bin/pytest -q -m "not slow"

# Only the slow tests: flows on the Prefect test server, Atari, the Hopper expert.
test-slow: $(STAMP)
	$(VENV)/bin/pytest -q -m slow

bench: $(STAMP)
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf results .pytest_cache
