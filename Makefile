# Two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
# torch first, pinned: on these machines torch==2.13.0 is a CPU build on disk (no CUDA download).
TORCH_SPEC ?= torch==2.13.0
PY := $(VENV)/bin/python
STAMP := $(VENV)/.husky-gym-installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "$(TORCH_SPEC)"
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# The main job for now: the thesis' open-loop gait with the roll PID, flat ground and beam.
demo: $(STAMP)
	mkdir -p results
	$(PY) -m husky_gym.locomotion.walk --scene flat --thrust pid --seconds 10 --plots results/walk_flat | tee results/walk_flat.json
	$(PY) -m husky_gym.locomotion.walk --scene beam --thrust pid --seconds 10 --plots results/walk_beam | tee results/walk_beam.json

test: $(STAMP)
	$(PY) -m ruff check husky_gym tests benchmarks
	$(PY) -m pytest -m "not slow"; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

lint: $(STAMP)
	$(PY) -m ruff check husky_gym tests benchmarks

clean:
	rm -rf $(VENV) results *.egg-info
