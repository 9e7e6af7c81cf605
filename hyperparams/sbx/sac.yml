# SBX (JAX) SAC per env id, in RL Zoo's format: train.py --backend sbx --algo sac. The class is
# ResidualSACJax (husky_gym/training/residual_sbx.py): SBX's SAC with ResidualSAC's
# residual_l2 and mean_init_gain, and log_std_init applied to the actor's log-std head (SBX has
# no gSDE; its policies otherwise ignore log_std_init and start with noise of about full scale).
# The settings are hyperparams/sac.yml's (torch) where SBX has them; gSDE (use_sde) has no
# counterpart in SBX and is left out.
HuskyWalk-v1: &walk
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: false
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  train_freq: 1
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(log_std_init=-2, net_arch=[256, 256])"

HuskyNarrowPath-v1: &narrowpath
  <<: *walk
  env_kwargs:
    base_thrust: pid

# The pushed narrow path on the thrust MPC: hyperparams/sac.yml's recipe (16 robots, one
# gradient step of batch 256 per vector step, 128x128, no warm-up, the residual cost and the
# initialisation at the base controller) without gSDE; the initial noise exp(-4) of full scale.
HuskyNarrowPathPush-v2: &push
  <<: *walk
  n_timesteps: !!float 2e5
  n_envs: 16
  normalize: "dict(norm_obs=True, norm_reward=False)"
  ent_coef: 'auto_0.01'
  learning_starts: 0
  residual_l2: 10.0
  mean_init_gain: 0.01
  policy_kwargs: "dict(log_std_init=-4, net_arch=[128, 128])"
  env_kwargs:
    base_thrust: mpc
    cone_cost_weight: 0.5
    residual_scale: [0.01, 0.01, 0.01]
    friction_range: [0.7, 1.3]
    trunk_mass_range: [0.9, 1.1]
    thrust_gain_range: [0.9, 1.1]
    beam_width_range: [0.9, 1.1]

# The ids as released train as their newer versions; HuskyNarrowPathPush-v0 as the narrow path.
HuskyWalk-v0: *walk
HuskyNarrowPath-v0: *narrowpath
HuskyNarrowPathPush-v0: *narrowpath
HuskyNarrowPathPush-v1: *push
HuskyLabTrot-v0: *walk
HuskyLine-v0: *narrowpath
# Not tuned for the speed command: the pushed path's recipe.
HuskyNarrowPathSpeed-v0: *push
