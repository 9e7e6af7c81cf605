n_timesteps: 200000
policy: MlpPolicy
n_envs: 16
normalize:
  norm_obs: true
  norm_reward: false
env_kwargs:
  base_thrust: mpc
  cone_cost_weight: 0.5
  residual_scale:
  - 0.01
  - 0.01
  - 0.01
  friction_range:
  - 0.7
  - 1.3
  trunk_mass_range:
  - 0.9
  - 1.1
  thrust_gain_range:
  - 0.9
  - 1.1
  beam_width_range:
  - 0.9
  - 1.1
policy_kwargs:
  log_std_init: -4
  net_arch:
  - 128
  - 128
algo_kwargs:
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  learning_starts: 0
  train_freq: 1
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  ent_coef: auto_0.01
  use_sde: true
  residual_l2: 10.0
  mean_init_gain: 0.01
