# The two commands of the README: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/afmpc demo -o out

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples

# The long experiments behind BENCHMARKS.md (tens of minutes on 2 cores); results in out/bench.
# First every timing of issue 13 side by side with commit BASE (default: the previous), interleaved.
BASE ?= HEAD~1
bench: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/bench_speed.py --base $(BASE) --out out/bench
	OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/bench_controllers.py --out out/bench
	OPENBLAS_NUM_THREADS=1 $(BIN)/python benchmarks/bench_walking.py --out out/bench
	$(BIN)/python benchmarks/bench_trajopt.py --out out/bench
	$(BIN)/afmpc height --compare -o out/bench/height
	$(BIN)/afmpc compare --courses 50 --seed 1000 -o out/bench/compare

clean:
	rm -rf $(VENV) out
