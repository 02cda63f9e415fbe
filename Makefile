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

# The main job, the whole loop on the shipped data: find the violations of the shipped
# M-VIPER tree, repair it without retraining (reproducing trees/crowdnav/xain.json bit
# for bit), certify the repair and verify the certificate, then measure the expert, the
# tree before and after repair and the reactive baseline on the held-out suite.
# `check` exits 1 on a violated spec; that is a finding, not a failure of the demo.
XV := $(PYTHON) -P -m xain_verify
demo: $(STAMP)
	mkdir -p runs/demo
	$(XV) show trees/crowdnav/mviper.json
	$(XV) check trees/crowdnav/mviper.json --show 3 || [ $$? -eq 1 ]
	$(XV) fix trees/crowdnav/mviper.json -o runs/demo/xain.json \
		--certificate runs/demo/xain.cert.json --report runs/demo/xain.report.json --show 3
	cmp runs/demo/xain.json trees/crowdnav/xain.json
	$(XV) verify-certificate runs/demo/xain.cert.json runs/demo/xain.json
	$(XV) check trees/examples/handbuilt.json --only-spec freezing || [ $$? -eq 1 ]
	$(XV) eval trees/crowdnav/expert.zip trees/crowdnav/mviper.json trees/crowdnav/xain.json \
		baseline --suite heldout --episodes 6 --seed 10000 \
		--json runs/demo/heldout.json --plot runs/demo

# The suite, then every docstring Example of the package (run from here: they read trees/).
test: $(STAMP)
	$(PYTHON) -m pytest -q
	$(PYTHON) -m pytest -q --doctest-modules xain_verify

test-slow: $(STAMP)
	$(PYTHON) -m pytest -q -m slow

lint: $(STAMP)
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .

bench: $(STAMP)
	for b in benchmarks/*.py; do $(PYTHON) $$b || exit 1; done
