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

# The pushed narrow path with domain randomisation on top of the thrust MPC, with PPO's env
# kwargs (base_thrust mpc, 1 cm residuals, cone cost 0.5, the randomisation ranges), 16 robots
# of the native vector env, one gradient step of batch 256 per vector step (update-to-data
# 1/16). The gradient step is the cost on this CPU (benchmarks/sac_time_breakdown.py of
# release 0.1.0, one thread: 6.4 ms with 128x128 nets, 14 ms with 256x256, against 2.5 ms for stepping all 16
# robots); 128x128 trains 1.45x faster than 256x256 with the same 100 % success.
# Plain SAC with these settings learns nothing (0 % success on 20 nominal episodes after 200k
# steps, with or without the 10k-step uniform warm-up, with or without gSDE): the actor's mean
# runs to +-0.5..0.8 of full scale within 4k steps (the young critic's slope), whatever the
# learning rate. train.py's SAC is ResidualSAC (husky_gym/training/residual_sac.py):
# residual_l2 10 (a cost on the action, scaled by the critic, that keeps the policy near the
# base controller unless the critic pays for more: 0 % without it, 100 % with it) and
# mean_init_gain 0.01 (the policy starts at the base controller). 99-100 % success on 100
# nominal episodes after 200k steps for seeds 0-2 (3-4 min each; the shipped
# sac-narrowpath-push is seed 1; ablations: experiments/sac_ablation.py). log_std_init applies
# only with gSDE (use_sde): SB3's plain SAC actor has a state-dependent log-std head
# initialised near 0 (std ~1, every residual at full-scale noise), which is what made the
# earlier runs fly. No warm-up (learning_starts 0):
# the first actions are the initial policy's, near the base controller's zero action.
HuskyNarrowPathPush-v2: &push
  <<: *husky-sac
  n_timesteps: !!float 2e5
  n_envs: 16
  normalize: "dict(norm_obs=True, norm_reward=False)"
  ent_coef: 'auto_0.01'
  learning_starts: 0
  use_sde: true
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
# The speed-command task: the pushed path's recipe (not tuned for it; residual_l2 also holds
# the clock action near the nominal clock).
HuskyNarrowPathSpeed-v0: *push
