# The smoke benchmark: every part of `deltahands benchmark` and `deltahands report` on a
# budget that fits CI (well under 2 minutes on a 2-core machine, tests/test_benchmark.py).
# The shipped config of each task with PPO shrunk (8 envs, 32-step rollouts) and 2048 env
# steps per run (the cap's episodes cut to 100 steps): nothing is learned; it checks the
# harness, not the hands.
name: smoke
description: CI smoke test of the benchmark harness (tiny PPO, 2048 env steps per run)
seeds: [0, 1]
random_actions: {samples: 16, sequence: 1, hold_steps: 10, seed: 0}
tasks:
  - task: cube
    timesteps: 2048
    set: &tiny
      num_envs: 8
      ppo.n_steps: 32
      ppo.batch_size: 128
      ppo.n_epochs: 1
      ppo.policy_kwargs: {net_arch: [32, 32], log_std_init: -1.0}
      eval.every_timesteps: 1024
      eval.episodes_during: 8
      eval.episodes_final: 8
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:circle", hand: paper-9, control: "synergy:circle", group: synergy}
  - task: cap
    timesteps: 2048
    set:
      <<: *tiny
      env.max_episode_steps: 100  # 5 s instead of 22.5 s: the evaluations stay short
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:circle", hand: paper-9, control: "synergy:circle", group: synergy}
  - task: cloth
    timesteps: 2048
    set:
      <<: *tiny
      env.max_episode_steps: 40  # 2 s instead of 6.25 s: the evaluations stay short
      # The shipped aids on a tiny budget: a few demos, a few BC epochs, their states.
      aids.demos.episodes: 4
      aids.bc.epochs: 2
      aids.bc_during.steps: 2
      aids.curriculum.episodes: 2
    action_spaces:
      - {name: paper-12, hand: paper-12}
      - {name: paper-9, hand: paper-9}
      - {name: paper-5, hand: paper-5}
      - {name: "synergy:square", hand: paper-9, control: "synergy:square", group: synergy}
