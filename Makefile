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

# Remake the shipped gaits. sprint and rotation are crawls (issue 24: one leg in the air at a
# time, the static rule of SPEC §6c). Stage 1, the crawl template at parameters searched on
# the physics (benchmarks/crawl_template_search.py on the nominal robot and 11 random robots
# of a training seed, the static bounds halved; the searches' logs are summarised in
# docs/RESULTS.md, and --budget 1 re-makes their best point, its score in the provenance).
# Stage 2, the robust fitness with the graded static rule (8 robots, p20), re-checked on 32
# robots it never met (evaluation.robustness). Each stage's command is in its file's
# provenance; about 30 minutes on 2 cores. The former shipped gaits hop, and are kept as
# sprint-dynamic and rotation-dynamic (their chain is in 6caaa00's Makefile); a robot with
# physics.walking: dynamic accepts them.
OPT = $(VENV)/bin/firmware-tools optimise --quiet
SEARCH = $(PY) benchmarks/crawl_template_search.py --budget 1 --robots 11 --tighten 0.5
SPRINT_CRAWL = {"stride": 0.037644526489510416, "reach": 0.06507740585704794, "height": 0.11044172201852176, "lift": 0.018327830750556114, "margin": 0.03264006993042311, "max_shift": 0.001150358350041386, "hover": 0.003908002454179423, "shift_beats": 2, "swing_beats": 3, "order": ["FL", "RR", "FR", "RL"]}
ROTATION_CRAWL = {"stride": 0.4153012577989246, "reach": 0.07941793241772407, "height": 0.11163452505047403, "lift": 0.010730682107699112, "margin": 0.030723895273977734, "max_shift": 0.025372616251065926, "hover": 0.0022549173160227353, "shift_beats": 3, "swing_beats": 6, "order": ["RL", "FL", "FR", "RR"]}
shipped-gaits: $(STAMP)
	$(SEARCH) --event sprint --seed 202 --start '$(SPRINT_CRAWL)' --name sprint \
	  --out gaits/crawl/sprint-template.yaml
	$(OPT) --event sprint --fitness robust --static graded --robots 8 --physics-cycles 4 \
	  --budget 200 --sigma0 0.002 --seed 0 --recheck 32 --from gaits/crawl/sprint-template.yaml \
	  --out gaits/crawl/sprint-robust.yaml --name sprint
	cp gaits/crawl/sprint-robust.yaml firmware_tools/data/sprint.yaml
	$(SEARCH) --event rotation --seed 203 --start '$(ROTATION_CRAWL)' --name rotation \
	  --out gaits/crawl/rotation-template.yaml
	$(OPT) --event rotation --fitness robust --static graded --robots 8 --physics-cycles 4 \
	  --budget 200 --sigma0 0.002 --seed 0 --recheck 32 \
	  --from gaits/crawl/rotation-template.yaml --out gaits/crawl/rotation-robust.yaml \
	  --name rotation
	cp gaits/crawl/rotation-robust.yaml firmware_tools/data/rotation.yaml

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) $(LOCK_VENV) .pytest_cache build dist *.egg-info
