# PPO for DeltaHands/ClothFold-v0, shared by every hand and action space of the task:
# override `env.hand` and `env.control` (deltahands train --task cloth --hand paper-5 --control synergy:square).
env_id: DeltaHands/ClothFold-v0
env:
  hand: paper-9
  control: actuators
  action_mode: delta
num_envs: 64
total_timesteps: 500000
seed: 0
normalize: {obs: true, reward: true, clip_obs: 10.0}
ppo:
  n_steps: 128
  batch_size: 4096
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
eval:
  every_timesteps: 50000
  episodes_during: 64
  episodes_final: 100
  seed: 1000000  # held-out seeds: training uses seed .. seed + num_envs - 1 and their resets
