env: HuskyNarrowPathSpeed-v0
algo: ppo
backend: sb3
timesteps: null
n_envs: null
vec_env: native
seed: 0
env_kwargs:
  residual_scale:
  - 0.03
  - 0.01
  - 0.01
  curriculum_levels: 3
  curriculum_speed:
  - 0.2
  - 0.4
  curriculum_advance_on: tracking
hyperparams: null
run_dir: /work/runs6/speedtr_s0
resume: null
device: auto
threads: 1
eval_freq: 200000
eval_episodes: 10
checkpoint_freq: 50000
progress_bar: false
verbose: 0
sim_threads: 1
