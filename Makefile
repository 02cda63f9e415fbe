# The two commands of README.md: `make demo` (main job on the shipped data) and
# `make test` (the test suite). Both install what they need first.
PYTHON ?= python3
STAMP := .install-stamp

.PHONY: install demo test test-slow lint bench

# torch first, from the CPU build on disk: a plain requirement would pull CUDA.
$(STAMP): pyproject.toml
	$(PYTHON) -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(PYTHON) -m pip install --quiet --disable-pip-version-check -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PYTHON) -m xain_verify show trees/examples/handbuilt.json
	$(PYTHON) -m xain_verify export trees/examples/handbuilt.json --to text

test: $(STAMP)
	$(PYTHON) -m pytest -q

test-slow: $(STAMP)
	$(PYTHON) -m pytest -q -m slow

lint: $(STAMP)
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .

bench: $(STAMP)
	for b in benchmarks/*.py; do $(PYTHON) $$b || exit 1; done
