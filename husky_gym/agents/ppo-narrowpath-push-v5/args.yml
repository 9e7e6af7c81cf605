env: HuskyNarrowPathPush-v2
algo: ppo
backend: sb3
timesteps: 2000000
n_envs: null
vec_env: native
seed: 0
env_kwargs:
  friction_range:
  - 0.55
  - 1.4
  trunk_mass_range:
  - 0.8
  - 1.2
  beam_width_range:
  - 0.7
  - 1.3
  residual_scale:
  - 0.01
  - 0.02
  - 0.01
  foot_placement: capture
hyperparams: null
run_dir: /work/runs4/train/capw_s0
resume: null
device: auto
threads: 1
eval_freq: 100000
eval_episodes: 16
checkpoint_freq: 50000
progress_bar: false
verbose: 0
sim_threads: 1
