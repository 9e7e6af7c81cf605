# Two commands do everything on a fresh machine: `make demo` and `make test`; `make docs` builds
# the documentation site into site/.
PYTHON ?= python3
VENV ?= .venv
# torch first, pinned: on these machines torch==2.13.0 is a CPU build on disk (no CUDA download).
TORCH_SPEC ?= torch==2.13.0
PY := $(VENV)/bin/python
STAMP := $(VENV)/.husky-gym-installed
DOCS_STAMP := $(VENV)/.husky-gym-docs-installed
export MUJOCO_GL ?= egl

.PHONY: demo test test-ray lint docs setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "$(TORCH_SPEC)"
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# The main job: the thesis' gait with the roll PID on both scenes, then PPO trained from scratch
# on the pushed narrow path (the ppo-narrowpath-push-v2 recipe on the stepping gait of mpc+step,
# foot_placement=capture, 16 robots in one process on the native vector env: about 6 minutes on
# 2 cores) and evaluated beside the strongest shipped agent and the baselines on identical
# seeded episodes. The agent's success on seeded episodes swings between
# checkpoints 50k steps apart (87-100 %, docs/results#make-demo): the best model is picked from
# evaluations every 50k steps of 16 randomised episodes (one batch of the 16 robots).
DEMO_STEPS ?= 600000
DEMO_EPISODES ?= 20
# Domain randomisation off for everyone: the agents were trained with it.
NOMINAL := "friction_range=(1.0,1.0)" "trunk_mass_range=(1.0,1.0)" "thrust_gain_range=(1.0,1.0)" "beam_width_range=(1.0,1.0)"
demo: $(STAMP)
	mkdir -p results
	@date +%s > results/.demo_start
	$(PY) -m husky_gym.evaluation.walk --scene flat --thrust pid --seconds 10 --plots results/walk_flat | tee results/walk_flat.json
	$(PY) -m husky_gym.evaluation.walk --scene beam --thrust pid --seconds 10 --plots results/walk_beam | tee results/walk_beam.json
	rm -rf results/demo_runs
	$(PY) train.py --algo ppo --env HuskyNarrowPathPush-v2 --timesteps $(DEMO_STEPS) --env-kwargs foot_placement=capture --eval-freq 50000 --eval-episodes 16 --run-dir results/demo_runs --no-progress-bar --verbose 0
	$(PY) evaluate.py --policies open-loop pid mpc mpc+step ppo-narrowpath-push-v5 results/demo_runs/ppo/HuskyNarrowPathPush-v2_1 --envs HuskyNarrowPath-v1 HuskyNarrowPathPush-v2 --env-kwargs $(NOMINAL) --episodes $(DEMO_EPISODES) --workers 2 --video --no-progress-bar --out results/eval
	@echo ""
	@echo "make demo finished in $$(( ($$(date +%s) - $$(cat results/.demo_start)) / 60 )) min $$(( ($$(date +%s) - $$(cat results/.demo_start)) % 60 )) s. Results:"
	@echo "  results/walk_flat/, results/walk_beam/   the walks with the roll PID: figures, snapshot (summaries: results/walk_*.json)"
	@echo "  results/demo_runs/ppo/HuskyNarrowPathPush-v2_1/   the trained agent (best_model.zip), its evaluations, TensorBoard logs (tb/)"
	@echo "  results/eval/results.md   the evaluation table above (results.csv: every episode, results.json)"
	@echo "  results/eval/comparison.png   success with 95 % intervals, distance, roll, cone violations, energy"
	@echo "  results/eval/learning_curves.png   the new agent's learning curves, from its TensorBoard logs"
	@echo "  results/eval/<env id>/   traces.png and one MP4 per policy, for each env"

test: $(STAMP)
	$(PY) -m ruff check husky_gym tests benchmarks experiments docs train.py evaluate.py
	$(PY) -m pytest -m "not slow"; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

# The RLlib backend (train.py --backend rllib) in a venv of its own: ray[rllib] pins gymnasium
# (1.2.2 for Ray 2.61), the low end of the range the package declares, while .venv has the
# newest. The fast suite runs there too, RLlib's tests included (a local Ray cluster with two
# EnvRunners, one killed mid-run), so the package, its tests and SB3 are checked at both ends.
RAY_VENV ?= .venv-ray
RAY_PY := $(RAY_VENV)/bin/python
RAY_STAMP := $(RAY_VENV)/.husky-gym-installed

$(RAY_STAMP): pyproject.toml
	test -x $(RAY_PY) || $(PYTHON) -m venv $(RAY_VENV)
	$(RAY_PY) -m pip install --quiet --upgrade pip
	$(RAY_PY) -m pip install --quiet "$(TORCH_SPEC)"
	$(RAY_PY) -m pip install --quiet -e ".[test,ray]"
	touch $(RAY_STAMP)

test-ray: $(RAY_STAMP)
	$(RAY_PY) -c "import gymnasium, ray; print('gymnasium', gymnasium.__version__, 'ray', ray.__version__)"
	$(RAY_PY) -m pytest -m "not slow"; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected"; exit 0; fi; exit $$rc

# The documentation site: the docs extra, then MkDocs with --strict (broken links, missing pages
# and undocumented markers fail); the site lands in site/.
docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict

$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

lint: $(STAMP)
	$(PY) -m ruff check husky_gym tests benchmarks experiments docs train.py evaluate.py

clean:
	rm -rf $(VENV) $(RAY_VENV) results site *.egg-info
