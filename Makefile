# Two commands for a new user: `make demo` and `make test`. Both create .venv when missing.
# `make setup` installs the exact versions in requirements-dev.lock (the versions the README's
# figures were measured with), then this project itself, editable, without dependencies.
# `make lock` re-resolves the lock after a change to pyproject.toml (keeping the other pins);
# `make lock-upgrade` moves every pin to the newest version the index has.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
LOCK := requirements-dev.lock
# pip-tools lives in its own venv, so the project's venv holds exactly the lock.
LOCK_VENV := $(VENV)-lock
PIP := --quiet --disable-pip-version-check

.PHONY: setup test demo lint gaits shipped-gaits bench lock lock-upgrade clean

$(STAMP): pyproject.toml $(LOCK)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -c 'import sys; assert sys.version_info >= (3, 11), "firmware-tools needs Python >= 3.11"'
	$(PY) -m pip install $(PIP) -r $(LOCK)
	$(PY) -m pip install $(PIP) --no-deps -e .
	@# compile the batched evaluator's kernels once (about 10 s), not in the first optimisation
	$(PY) -m firmware_tools.sim.batch
	@touch $(STAMP)

setup: $(STAMP)

# Any non-zero pytest exit fails, 5 (no tests collected) included; make itself then exits 2.
test: $(STAMP)
	@$(PY) -m pytest || { rc=$$?; echo "make test: pytest exit $$rc" >&2; exit $$rc; }

demo: $(STAMP)
	$(VENV)/bin/firmware-tools demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports --no-cache

$(LOCK_VENV)/bin/pip-compile:
	@test -x $(LOCK_VENV)/bin/python || $(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install $(PIP) 'pip-tools>=7.4'

# No index URLs or find-links in the file: the lock names versions, pip's own configuration
# says where to get them.
COMPILE = $(LOCK_VENV)/bin/pip-compile --quiet --extra dev --strip-extras --no-emit-find-links \
	--no-emit-index-url --no-emit-trusted-host --output-file $(LOCK) pyproject.toml

lock: $(LOCK_VENV)/bin/pip-compile
	$(COMPILE)

lock-upgrade: $(LOCK_VENV)/bin/pip-compile
	$(COMPILE) --upgrade

# Regenerate the hand-made starting gaits (the trots) from their foot paths, into the package
# data. They are written rounded (1e-12 rad, figures 1e-9), so git stays clean on any machine.
# The sprint's stance stroke is cut into 5 moves: with 4, at v_m 3 its stance feet slip 3.8 mm
# (over slip_tol) while a group waits for its pair to lift off; with 5, 0.27 mm.
gaits: $(STAMP)
	$(VENV)/bin/firmware-tools trot --event sprint --stance 5 --out firmware_tools/data/trot-sprint.yaml
	$(VENV)/bin/firmware-tools trot --event rotation --out firmware_tools/data/trot-rotation.yaml

# Remake the shipped optimised gaits exactly as the README says: CMA-ES, symmetric, on the
# physics fitness (the grounded score confirmed by MuJoCo), 6 cycles per candidate from the
# trot, then 20 cycles from there (about 5 minutes per event on 2 cores). The gaits go into
# the package data; their histories (CSV, Figure 7) stay in gaits/.
SHIP = --fitness physics --symmetric --seed 0 --quiet
shipped-gaits: $(STAMP)
	@for e in sprint rotation; do \
	  $(VENV)/bin/firmware-tools optimise --event $$e $(SHIP) --physics-cycles 6 --budget 3000 \
	    --sigma0 0.005 --out gaits/stage1/$$e.yaml || exit 1; \
	  $(VENV)/bin/firmware-tools optimise --event $$e $(SHIP) --physics-cycles 20 --budget 600 \
	    --sigma0 0.003 --from gaits/stage1/$$e.yaml --out firmware_tools/data/$$e.yaml \
	    --history gaits/$$e.history.csv --plot gaits/$$e.history.png || exit 1; \
	done

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(LOCK_VENV) .pytest_cache build dist *.egg-info
