aids:
  bc:
    enabled: true
    epochs: 30
  bc_during:
    anneal_timesteps: 1000000
    coef: 1.0
    enabled: true
    steps: 10
  curriculum:
    anneal_timesteps: 1000000
    enabled: true
    fraction: 0.3
  demos:
    episodes: 200
    noise: 0.05
env:
  action_mode: delta
  control: actuators
  hand: paper-5
env_id: DeltaHands/CableArrange-v0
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
  batch_size: 4096
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.99
  learning_rate: 0.0003
  max_grad_norm: 0.5
  n_epochs: 5
  n_steps: 128
  policy_kwargs:
    log_std_init: -1.0
    net_arch:
    - 256
    - 256
  vf_coef: 0.5
seed: 2
total_timesteps: 1000000
