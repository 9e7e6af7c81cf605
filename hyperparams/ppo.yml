# PPO defaults per env id, in RL Zoo's format (python -m rl_zoo3.train --conf-file reads it too).
# On the beam the agent learns a correction on top of the roll PID (base_thrust: pid): from
# scratch PPO spends its first hundreds of thousands of steps learning not to fall in roll.
# Small initial action noise (log_std -2.5) and step size (1e-4): the base is already a
# working controller, and with log_std -1.5 and 3e-4 the narrow-path agent lost the full
# episodes it had at 40k steps (evaluation episode length fell from 1000 to about 250).
# As released: one env, rollouts of 2048 steps (HuskyWalk-v0 and the recipes built on it below
# that reproduce published results).
HuskyWalk-v0: &husky-ppo
  n_timesteps: !!float 8e5
  policy: 'MlpPolicy'
  n_envs: 1
  normalize: true
  n_steps: 2048
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-2.5, net_arch=dict(pi=[128, 128], vf=[128, 128]))"

# The same rollouts from 16 robots of the native vector env (16 x 128 = 2048 steps), as the push
# recipe does since HuskyNarrowPathPush-v2: the same updates, about 4 x the env steps/s.
HuskyWalk-v1:
  <<: *husky-ppo
  n_envs: 16
  n_steps: 128

HuskyNarrowPath-v0: &narrowpath
  <<: *husky-ppo
  env_kwargs:
    base_thrust: pid

HuskyNarrowPath-v1:
  <<: *narrowpath
  n_envs: 16
  n_steps: 128

# The pushed narrow path: the shipped agent's recipe (husky_gym/agents/ppo-narrowpath-push).
# A residual on top of the thrust MPC (base_thrust: mpc), with domain randomisation (friction,
# trunk mass, thrust gain, beam width) and a cone cost five times the env's default, so the
# agent does not buy speed by skating (the narrow-path agent's cone-violation rate was 0.72).
# Foot residuals scaled to 1 cm: i.i.d. residual noise of std 0.08 at the default 3 cm scale
# (2.4 mm per step) took the zero action's success on this env from 6/10 to 0/10, and a run
# with the 3 cm scale and log_std -3.5 fell from 80 % to 20-30 % evaluation success by 240k
# steps while the 1 cm one rose to 80-90 %. The same recipe on top of the roll PID
# (base_thrust: pid, 1.2M steps) is the pid-residual comparison in docs/results/index.md.
HuskyNarrowPathPush-v1: &push
  <<: *husky-ppo
  n_timesteps: !!float 6e5
  env_kwargs:
    base_thrust: mpc
    cone_cost_weight: 0.5
    friction_range: [0.7, 1.3]
    trunk_mass_range: [0.9, 1.1]
    thrust_gain_range: [0.9, 1.1]
    beam_width_range: [0.9, 1.1]
    residual_scale: [0.01, 0.01, 0.01]

# The pushed narrow path on the native vector env: the same recipe over 16 robots, rollouts of
# 16 x 128 = 2048 steps as before (husky_gym/agents/ppo-narrowpath-push-v2). The robust agent
# husky_gym/agents/ppo-narrowpath-push-v3 is this entry with 2 M steps and wider randomisation
# over a 2 cm lateral foot residual: --timesteps 2000000 --env-kwargs
# 'friction_range=(0.55,1.4)' 'trunk_mass_range=(0.8,1.2)' 'beam_width_range=(0.75,1.25)'
# 'residual_scale=(0.01,0.02,0.01)' (its model card; make demo trains this entry as it is).
HuskyNarrowPathPush-v2:
  <<: *push
  n_envs: 16
  n_steps: 128

# The push recipe on the speed-command task, the clock action learned too: twice the tracking
# reward and twice the cone cost of the push recipe (the shipped ppo-narrowpath-speed; the
# sweep of both weights is on docs/environments/HuskyNarrowPathSpeed-v0.md).
HuskyNarrowPathSpeed-v0:
  <<: *push
  n_timesteps: !!float 2e6
  n_envs: 16
  n_steps: 128
  env_kwargs:
    base_thrust: mpc
    cone_cost_weight: 1.0
    tracking_reward_weight: 2.0
    friction_range: [0.7, 1.3]
    trunk_mass_range: [0.9, 1.1]
    thrust_gain_range: [0.9, 1.1]
    beam_width_range: [0.9, 1.1]
    residual_scale: [0.03, 0.01, 0.01]  # 3 cm forward: the stride's length to walk faster with

# The pushed path as released (its observation's previous_action lags one step) trains as the
# released narrow path.
HuskyNarrowPathPush-v0: *narrowpath
# The lab set-up: the walk recipe; the id's own kwargs (cross feet, rope, stabilize base).
HuskyLabTrot-v0: *husky-ppo
# The 0.05 m line (its beam, stance and gait kwargs come with the id): the pushed path's recipe
# on the native vector env, a residual on top of the thrust MPC with its randomisation ranges
# (the beam width's 0.9-1.1 scales the 0.05 m line); no pushes, as the id has none.
HuskyLine-v0:
  <<: *push
  n_envs: 16
  n_steps: 128
