# The paper benchmark: which action space learns which task fastest and best.
# deltahands benchmark training/suites/paper.yaml --out training/results/benchmark_paper [--tasks cube cap]
#
# Every task with paper-12, paper-9 and paper-5 on their actuators and, on paper-9, the
# task's software synergy (circle for cube and cap, square for cloth and cable): 5 seeds each
# for the cube and the cap (a run costs minutes), 3 for the cloth and the cable. Each
# run uses the task's one shipped PPO config (python/deltahands/configs/, the same files as
# training/configs/) unchanged but for the step budget and a denser evaluation curve
# (every 100k env steps, 50k for the cloth; 64 held-out episodes, 100 at the end). The
# cable's row is 1M env steps per run with the cable's shipped config. Every run is evaluated
# one episode per held-out seed (deltahands.training.evaluation) and keeps its policy files.
# Runs go seed by seed (every cell's seed 0 first), so a suite stopped half-way already has
# every cell. Tasks whose env is not registered yet (ClothFold while it is being built)
# are skipped and reported.
name: paper
description: >-
  Tasks x action spaces x 5 seeds (cube, cap) or 3 (cloth, cable), PPO with each task's
  shipped config; 1M env steps per run for cube, cap and cable, 0.5M for cloth.
seeds: [0, 1, 2]
# Training-free measure: 1024 sequences of 2 uniformly random absolute actions, each held
# 30 env steps (1.5 s), from the task's start state.
random_actions: {samples: 1024, sequence: 2, hold_steps: 30, seed: 0}
tasks:
  - task: cube
    timesteps: 1000000
    seeds: [0, 1, 2, 3, 4]
    set: {eval.every_timesteps: 100000}
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:circle", hand: paper-9, control: "synergy:circle", group: synergy}
  - task: cap
    timesteps: 1000000
    seeds: [0, 1, 2, 3, 4]
    set: {eval.every_timesteps: 100000}
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:circle", hand: paper-9, control: "synergy:circle", group: synergy}
  - task: cloth
    timesteps: 500000
    set: {eval.every_timesteps: 50000}
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:square", hand: paper-9, control: "synergy:square", group: synergy}
  - task: cable
    timesteps: 1000000
    set: {eval.every_timesteps: 100000}
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:square", hand: paper-9, control: "synergy:square", group: synergy}
