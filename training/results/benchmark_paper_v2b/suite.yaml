name: paper
description: Tasks x action spaces x 5 seeds (cube, cap) or 3 (cloth, cable), PPO
  with each task's shipped config; 1M env steps per run for cube, cap and cable, 0.5M
  for cloth.
seeds:
- 0
- 1
- 2
random_actions:
  samples: 1024
  sequence: 2
  hold_steps: 30
  seed: 0
tasks:
- task: cube
  timesteps: 1000000
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  set:
    eval.every_timesteps: 100000
  action_spaces:
  - name: paper-12
    hand: paper-12
  - name: paper-9
    hand: paper-9
  - name: paper-5
    hand: paper-5
  - name: synergy:circle
    hand: paper-9
    control: synergy:circle
    group: synergy
  name: CubeReposition
  env_id: DeltaHands/CubeReposition-v0
- task: cap
  timesteps: 1000000
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  set:
    eval.every_timesteps: 100000
  action_spaces:
  - name: paper-12
    hand: paper-12
  - name: paper-9
    hand: paper-9
  - name: paper-5
    hand: paper-5
  - name: synergy:circle
    hand: paper-9
    control: synergy:circle
    group: synergy
  name: CapTwist
  env_id: DeltaHands/CapTwist-v0
- task: cloth
  timesteps: 500000
  set:
    eval.every_timesteps: 50000
  action_spaces:
  - name: paper-12
    hand: paper-12
  - name: paper-9
    hand: paper-9
  - name: paper-5
    hand: paper-5
  - name: synergy:square
    hand: paper-9
    control: synergy:square
    group: synergy
  name: ClothFold
  env_id: DeltaHands/ClothFold-v0
- task: cable
  timesteps: 1000000
  set:
    eval.every_timesteps: 100000
  action_spaces:
  - name: paper-12
    hand: paper-12
  - name: paper-9
    hand: paper-9
  - name: paper-5
    hand: paper-5
  - name: synergy:square
    hand: paper-9
    control: synergy:square
    group: synergy
  name: CableArrange
  env_id: DeltaHands/CableArrange-v0
