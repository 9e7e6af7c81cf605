n_timesteps: 2000000
policy: MlpPolicy
n_envs: 16
normalize:
  norm_obs: true
  norm_reward: true
env_kwargs:
  base_thrust: mpc
  cone_cost_weight: 1.0
  tracking_reward_weight: 2.0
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
  residual_scale:
  - 0.03
  - 0.01
  - 0.01
  curriculum_levels: 3
  curriculum_speed:
  - 0.2
  - 0.4
  curriculum_advance_on: tracking
policy_kwargs:
  log_std_init: -2.5
  net_arch:
    pi:
    - 128
    - 128
    vf:
    - 128
    - 128
algo_kwargs:
  n_steps: 128
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0001
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
