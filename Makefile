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
	@# compile the batched evaluator's and the fast physics' kernels once (about 10 s each),
	@# not in the first optimisation
	$(PY) -m firmware_tools.sim.batch
	$(PY) -m firmware_tools.physics.fast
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
gaits: $(STAMP)
	$(VENV)/bin/firmware-tools trot --event sprint --out firmware_tools/data/trot-sprint.yaml
	$(VENV)/bin/firmware-tools trot --event rotation --out firmware_tools/data/trot-rotation.yaml

# Remake the shipped optimised gaits as they were made for the physical servo (v_m 3), from
# the former shipped gaits' waypoints re-recorded for this robot (gaits/stage0/E.yaml): a
# grounded pass, then the physics fitness (symmetric, CMA-ES, seed 0) at 6 and at 20 cycles.
# Then the robust fitness (issue 13: the 20th percentile of the speed over 8 random robots,
# a fall or fault counting 0; --static ignore: issue 18's static-walking rule, which no
# two-group gait meets on random robots, docs/RESULTS.md, is left to the report). Each
# stage's command is in its gait file's provenance. About 30 minutes on 2 cores with the
# fast evaluator. The stored gaits' stages ran before the stance feed-forward except the
# last (robust) one, which ran from the then-shipped gaits (gaits/stage3/*-physics20.yaml).
OPT = $(VENV)/bin/firmware-tools optimise --symmetric --seed 0 --quiet
shipped-gaits: $(STAMP)
	$(OPT) --event rotation --fitness grounded --budget 5000 --sigma0 0.002 \
	  --from gaits/stage0/rotation.yaml --out gaits/stage0/rotation-grounded.yaml
	$(OPT) --event rotation --fitness physics --physics-cycles 6 --budget 150 --sigma0 0.003 \
	  --from gaits/stage0/rotation-grounded.yaml --out gaits/stage1/rotation.yaml
	$(OPT) --event rotation --fitness physics --physics-cycles 20 --budget 60 --sigma0 0.002 \
	  --from gaits/stage1/rotation.yaml --out gaits/stage3/rotation-physics20.yaml --name rotation
	$(OPT) --event rotation --fitness robust --static ignore --robots 8 --physics-cycles 6 \
	  --budget 150 --sigma0 0.002 --recheck 32 --from gaits/stage3/rotation-physics20.yaml \
	  --out firmware_tools/data/rotation.yaml --name rotation \
	  --history gaits/rotation.history.csv --plot gaits/rotation.history.png
	$(OPT) --event sprint --fitness grounded --budget 5000 --sigma0 0.002 \
	  --from gaits/stage0/sprint.yaml --out gaits/stage0/sprint-grounded.yaml
	$(OPT) --event sprint --fitness physics --physics-cycles 6 --budget 150 --sigma0 0.003 \
	  --from gaits/stage0/sprint-grounded.yaml --out gaits/stage1/sprint.yaml
	$(OPT) --event sprint --fitness physics --physics-cycles 20 --budget 60 --sigma0 0.002 \
	  --from gaits/stage1/sprint.yaml --out gaits/stage1/sprint-20.yaml
	$(OPT) --event sprint --fitness physics --physics-cycles 6 --budget 1500 --sigma0 0.005 \
	  --from gaits/stage1/sprint-20.yaml --out gaits/stage2/sprint.yaml
	$(OPT) --event sprint --fitness physics --physics-cycles 20 --budget 200 --sigma0 0.003 \
	  --from gaits/stage2/sprint.yaml --out gaits/stage2/sprint-20.yaml
	$(OPT) --event sprint --fitness physics --physics-cycles 20 --budget 200 --sigma0 0.002 \
	  --from gaits/stage2/sprint-20.yaml --out gaits/stage2/sprint-20b.yaml
	$(OPT) --event sprint --fitness physics --physics-cycles 20 --budget 200 --sigma0 0.002 \
	  --from gaits/stage2/sprint-20b.yaml --out gaits/stage3/sprint-physics20.yaml --name sprint
	$(OPT) --event sprint --fitness robust --static ignore --robots 8 --physics-cycles 10 \
	  --budget 300 --sigma0 0.002 --recheck 32 --from gaits/stage3/sprint-physics20.yaml \
	  --out firmware_tools/data/sprint.yaml --name sprint \
	  --history gaits/sprint.history.csv --plot gaits/sprint.history.png

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(LOCK_VENV) .pytest_cache build dist *.egg-info
