# PPO defaults per env id, in RL Zoo's format (python -m rl_zoo3.train --conf-file reads it too).
# On the beam the agent learns a correction on top of the roll PID (base_thrust: pid): from
# scratch PPO spends its first hundreds of thousands of steps learning not to fall in roll.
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
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.5, net_arch=dict(pi=[128, 128], vf=[128, 128]))"

HuskyNarrowPath-v0:
  <<: *husky-ppo
  env_kwargs:
    base_thrust: pid

HuskyNarrowPathPush-v0:
  <<: *husky-ppo
  env_kwargs:
    base_thrust: pid
