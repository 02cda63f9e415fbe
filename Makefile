# The two commands of README.md: `make demo` (main job on the shipped data) and
# `make test` (the test suite). Both install what they need first.
PYTHON ?= python3
STAMP := .install-stamp
# `python -P`: the working directory is not put on sys.path, so a stray `gymnasium.py`
# (or any file named like an imported module) in it is never run.

.PHONY: install demo test test-slow lint bench

# torch first, from the CPU build on disk: a plain requirement would pull CUDA.
$(STAMP): pyproject.toml
	$(PYTHON) -m pip install --quiet --disable-pip-version-check torch==2.13.0
	$(PYTHON) -m pip install --quiet --disable-pip-version-check -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

# The main job: certify the shipped trees and evaluate them on the held-out world.
# `check` exits 1 on a violated spec; that is a finding, not a failure of the demo.
demo: $(STAMP)
	mkdir -p runs/demo
	$(PYTHON) -P -m xain_verify show trees/crowdnav/mviper.json
	$(PYTHON) -P -m xain_verify check trees/crowdnav/mviper.json --show 3 \
		--format text --certificate runs/demo/mviper.cert.json || [ $$? -eq 1 ]
	$(PYTHON) -P -m xain_verify check trees/examples/handbuilt.json || [ $$? -eq 1 ]
	$(PYTHON) -P -m xain_verify check trees/examples/handbuilt_repaired.json \
		--certificate runs/demo/handbuilt_repaired.cert.json
	$(PYTHON) -P -m xain_verify eval trees/crowdnav/expert.zip trees/crowdnav/mviper.json baseline \
		--scenario heldout_plus --episodes 20 --seed 0 --json runs/demo/heldout.json --plot runs/demo

test: $(STAMP)
	$(PYTHON) -m pytest -q

test-slow: $(STAMP)
	$(PYTHON) -m pytest -q -m slow

lint: $(STAMP)
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .

bench: $(STAMP)
	for b in benchmarks/*.py; do $(PYTHON) $$b || exit 1; done
