# PPO for DeltaHands/CableArrange-v0 (goal="straight"), shared by every hand and action space of the task,
# the cloth's recipe unchanged (the same network, budget and aids) until the cable's own is tuned:
# override `env.hand` and `env.control` (deltahands train --task cable --hand paper-5 --control synergy:square).
env_id: DeltaHands/CableArrange-v0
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
# Training aids (deltahands.training.aids; docs/training.md): 200 scripted straightenings recorded at the
# start in this action space with DART noise 0.05 on the executed actions, behaviour
# cloning of the policy (and value) on them, a BC term after each PPO update, and 30% of
# the training episodes started from states along the demos; both annealed linearly
# towards 0 at 1M steps, so at the end of the 0.5M budget they are at half strength.
# The task (reward, success, metrics) is the env's: the aids change only the training.
aids:
  demos: {episodes: 200, noise: 0.05}
  bc: {enabled: true, epochs: 30}
  bc_during: {enabled: true, coef: 1.0, steps: 10, anneal_timesteps: 1000000}
  curriculum: {enabled: true, fraction: 0.3, anneal_timesteps: 1000000}
