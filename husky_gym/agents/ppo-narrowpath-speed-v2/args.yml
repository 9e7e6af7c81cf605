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
hyperparams: null
run_dir: /work/runs/speed-x3
resume: null
device: auto
threads: 1
eval_freq: 200000
eval_episodes: 10
checkpoint_freq: 50000
progress_bar: false
verbose: 0
sim_threads: 1
