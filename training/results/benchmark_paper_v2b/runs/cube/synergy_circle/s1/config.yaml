env:
  action_mode: delta
  control: synergy:circle
  hand: paper-9
env_id: DeltaHands/CubeReposition-v0
eval:
  episodes_during: 64
  episodes_final: 100
  every_timesteps: 100000
  seed: 1000000
normalize:
  clip_obs: 10.0
  obs: true
  reward: true
num_envs: 64
ppo:
  batch_size: 2048
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.98
  learning_rate: 0.0003
  max_grad_norm: 0.5
  n_epochs: 5
  n_steps: 64
  policy_kwargs:
    log_std_init: -1.0
    net_arch:
    - 256
    - 256
  vf_coef: 0.5
seed: 1
total_timesteps: 1000000
