# SAC defaults per env id, in RL Zoo's format.
HuskyWalk-v1: &husky-sac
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
  <<: *husky-sac
  env_kwargs:
    base_thrust: pid

# The pushed narrow path with domain randomisation on top of the thrust MPC (as PPO's entry).
# Foot-residual noise is what breaks the gait here (i.i.d. 2.4 mm per step took the zero
# action's success from 6/10 to 0/10), so the residuals are scaled to 1 cm, the initial
# policy std is e^-3 and the entropy coefficient starts at 0.01 (auto-tuned from there).
HuskyNarrowPathPush-v2: &push
  <<: *husky-sac
  n_timesteps: !!float 2e5
  normalize: "dict(norm_obs=True, norm_reward=False)"
  ent_coef: 'auto_0.01'
  learning_starts: 10000
  policy_kwargs: "dict(log_std_init=-3, net_arch=[256, 256])"
  env_kwargs:
    base_thrust: mpc
    cone_cost_weight: 0.5
    residual_scale: [0.01, 0.01, 0.01]
    friction_range: [0.7, 1.3]
    trunk_mass_range: [0.9, 1.1]
    thrust_gain_range: [0.9, 1.1]
    beam_width_range: [0.9, 1.1]

# The ids as released (their observation's previous_action lags one step) train as their newer
# versions; HuskyNarrowPathPush-v0 as the narrow path.
HuskyWalk-v0: *husky-sac
HuskyNarrowPath-v0: *narrowpath
HuskyNarrowPathPush-v0: *narrowpath
HuskyNarrowPathPush-v1: *push
# The lab set-up: the walk recipe; the id's own kwargs (cross feet, rope, stabilize base).
HuskyLabTrot-v0: *husky-sac
# The 0.05 m line: the narrow path's recipe (its kwargs come with the id).
HuskyLine-v0: *narrowpath
