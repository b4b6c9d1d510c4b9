# sphcli: every target sets itself up on a fresh machine (venv + editable install).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# One numba cache for tests, CI and runs, inside the build tree (numba compiles per process).
export NUMBA_CACHE_DIR := $(CURDIR)/build/numba_cache

.PHONY: run test validate datasets datasets-rpf datasets-ldc datasets-dam bench fuzz regen docs lint clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

install: $(BIN)/.installed

run: $(BIN)/.installed  ## run the default scenario (thesis reference) and say where the file is
	$(BIN)/sphcli run scenarios/thesis.toml -o out/thesis.h5 --force
	@echo "trajectory: out/thesis.h5 (ParaView: out/thesis.xdmf; inspect: $(BIN)/sphcli inspect out/thesis.h5)"

# two pytest workers, whole files each (a file's tests share what its first test compiled);
# TEST_WORKERS=0 runs the suite in one process
TEST_WORKERS ?= 2
test: $(BIN)/.installed  ## the whole test suite (validation runs excluded)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=25

validate: $(BIN)/.installed  ## long physics validation runs; their figures into docs/validation.md
	$(BIN)/python -m pytest -q -m validate; rc=$$?; \
	$(BIN)/python -m tests.validation.report --update docs/validation.md; exit $$rc

TGV_SEEDS ?= 200
datasets: $(BIN)/.installed  ## LagrangeBench's 2D TGV set: out/datasets/2D_TGV_2500_10kevery100 (TGV_SEEDS=200)
	$(BIN)/sphcli sweep scenarios/datasets/lagrangebench/tgv.toml --seeds $(TGV_SEEDS) -o out/lb_tgv --jobs 2
	$(BIN)/sphcli export out/lb_tgv --format lagrangebench --case TGV --name 2D_TGV_2500_10kevery100 -o out/datasets --force

# The other three LagrangeBench 2D sets (docs/datasets.md): hours each; re-running a target
# continues it (completed members are kept, a killed long trajectory resumes from its newest
# checkpoint).
datasets-rpf: $(BIN)/.installed  ## LagrangeBench's 2D RPF set: one 2050 s trajectory (about 3 h of a core)
	$(BIN)/sphcli sweep scenarios/datasets/lagrangebench/rpf.toml -o out/lb_rpf --checkpoint-every 20000 --no-contact-sheet
	$(BIN)/sphcli export out/lb_rpf --format lagrangebench --case RPF --skip-frames 998 --allow-sparse-frames --name 2D_RPF_3200_20kevery100 -o out/datasets --force

datasets-ldc: $(BIN)/.installed  ## LagrangeBench's 2D LDC set: one 850 s trajectory (about 1.5 h of a core)
	$(BIN)/sphcli sweep scenarios/datasets/lagrangebench/ldc.toml -o out/lb_ldc --checkpoint-every 20000 --no-contact-sheet
	$(BIN)/sphcli export out/lb_ldc --format lagrangebench --case LDC --skip-frames 1248 --name 2D_LDC_2708_10kevery100 -o out/datasets --force

datasets-dam: $(BIN)/.installed  ## LagrangeBench's 2D DAM set: 100 seeds (about 5 h of a core)
	$(BIN)/sphcli sweep scenarios/datasets/lagrangebench/dam.toml --seeds 100 -o out/lb_dam --jobs 2 --no-contact-sheet
	$(BIN)/sphcli export out/lb_dam --format lagrangebench --case DAM --name 2D_DAM_5740_20kevery100 -o out/datasets --force

bench: $(BIN)/.installed  ## benchmarks: figures printed and recorded in benchmarks/results/
	mkdir -p benchmarks/results
	$(BIN)/sphcli bench -o benchmarks/results/bench_ddr.json
	$(BIN)/python -m benchmarks.bench_terms --json benchmarks/results/bench_terms.json
	$(BIN)/python -m benchmarks.bench_wcsph --json benchmarks/results/bench_wcsph.json
	$(BIN)/python -m benchmarks.bench_periodic --json benchmarks/results/bench_periodic.json
	$(BIN)/python -m benchmarks.bench_dfsph --json benchmarks/results/bench_dfsph.json
	$(BIN)/python benchmarks/bench_render.py

FUZZ_MINUTES ?= 10
fuzz: $(BIN)/.installed  ## random fuzzing of every input for FUZZ_MINUTES; failures saved in tests/corpus/
	SPHCLI_FUZZ_ALL=1 $(BIN)/python -m tests.property.fuzz --minutes $(FUZZ_MINUTES)

regen: $(BIN)/.installed  ## rewrite the regression snapshots ON PURPOSE (say why in the commit)
	$(BIN)/python -m tests.snapshots.regen
	SPHCLI_REGEN=1 $(BIN)/python -m pytest -q tests/cli/test_render.py

docs: $(BIN)/.installed  ## regenerate the key reference in docs/keys.md from the schema
	$(BIN)/python -m sphcli.cli.keyref --update docs/keys.md

lint: $(BIN)/.installed  ## ruff (default rules)
	$(BIN)/ruff check .

clean:
	rm -rf build out .pytest_cache
