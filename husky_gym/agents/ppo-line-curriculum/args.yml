env: HuskyLine-v0
algo: ppo
backend: sb3
timesteps: null
n_envs: null
vec_env: native
seed: 0
env_kwargs:
  curriculum_levels: 3
  curriculum_beam_width:
  - 0.1
  - 0.05
hyperparams: null
run_dir: /work/runs6/linecur_s0
resume: null
device: auto
threads: 1
eval_freq: 20000
eval_episodes: 5
checkpoint_freq: 50000
progress_bar: false
verbose: 0
sim_threads: 1
