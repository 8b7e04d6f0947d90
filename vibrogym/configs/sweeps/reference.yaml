# The reference agents of protocol v2 (issue 27): every learned family on every task at the
# tasks' first declared budget (1e5 env steps), 5 training seeds, each family's recipe chosen
# first by an Optuna search on the task's validation split. Run with
#   vibrogym train --sweep reference --dry-run          # what it would do, what is finished
#   vibrogym train --sweep reference --workers 2        # Ray, local, one run per core
# Format: vibrogym/tasks/sweep_plan.py (docs/agents.md, "Sweeps"). The defaults stay in the
# agent configs (vibrogym/configs/agents/*.yml, rl-baselines3-zoo style); the spaces below
# are searched around them. The tasks declare their learner observation (task.observation:
# obs_actions on the structures, obs_speed on the AMB), applied by training itself, so no
# entry overrides an observation.
#
# Family names keep the board's v1 row names at 1e5 steps (ppo_1e5, recurrent_ppo_1e5,
# ppo_linear, sac, td3, apg), so a shipped v2 seed replaces the v1 agent of the same
# directory name; the v1 rows at other budgets (ppo at 5e4, ppo_1e6, recurrent_ppo at
# 2.6e4) are not retrained.
#
# Search budgets: PPO-family trials at 5e4 env steps (half the final budget), SAC / TD3 at
# 2e4 (a run at 1e5 costs 15-40 min on these cores, docs/agents.md), APG at the full 1e5
# (20 s a run). The search seed 0 is not one of the reported seeds.
version: 1
description: protocol v2 reference agents, Optuna on validation then 5 seeds at 1e5 env steps
output: training/reference-v2
defaults:
  seeds: [1, 2, 3, 4, 5]
  search: {seed: 0}

families:
  ppo_1e5:
    algo: ppo
    config: ppo.yml
    search:
      trials: 16
      startup_trials: 5
      space: &ppo_space
        learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true, schedule: linear}
        n_steps: {type: categorical, choices: [128, 256, 512]}   # x 8 copies per rollout
        batch_size: {type: categorical, choices: [64, 128, 256]}
        n_epochs: {type: categorical, choices: [5, 10, 20]}
        gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
        policy_kwargs.log_std_init: {type: float, low: -2.0, high: 0.0}
  ppo_linear:
    algo: ppo
    config: ppo_linear.yml
    search:
      trials: 16
      startup_trials: 5
      space: *ppo_space
  recurrent_ppo_1e5:
    algo: recurrent_ppo
    config: recurrent_ppo.yml
    search:
      trials: 12
      startup_trials: 4
      space:
        learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true, schedule: linear}
        n_steps: {type: categorical, choices: [128, 256]}
        batch_size: {type: categorical, choices: [256, 512]}
        n_epochs: {type: categorical, choices: [5, 10]}
        gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
        policy_kwargs.lstm_hidden_size: {type: categorical, choices: [16, 32, 64]}
  sac:
    algo: sac
    config: sac.yml
    search:
      trials: 8
      startup_trials: 4
      space:
        learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
        batch_size: {type: categorical, choices: [128, 256, 512]}
        tau: {type: categorical, choices: [0.005, 0.01, 0.02]}
        gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
        target_entropy: {type: float, low: -8.0, high: -1.0}
  td3:
    algo: td3
    config: td3.yml
    search:
      trials: 8
      startup_trials: 4
      space:
        learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
        batch_size: {type: categorical, choices: [128, 256, 512]}
        tau: {type: categorical, choices: [0.005, 0.01, 0.02]}
        gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
        noise_std: {type: float, low: 0.05, high: 0.3}
  apg:
    algo: apg
    config: apg.yml
    search:
      trials: 16
      startup_trials: 5
      space:
        learning_rate: {type: float, low: 3.0e-3, high: 1.0e-1, log: true, schedule: linear}
        horizon: {type: categorical, choices: [32, 64, 128]}
        max_grad_norm: {type: categorical, choices: [0.5, 1.0, 2.0]}
        policy_kwargs.action_window: {type: categorical, choices: [4, 8]}

# eval_freq: env steps between validations (checkpoint candidates). PPO rollouts are
# n_steps x 8 = 1024-4096 env steps, and 16384 is a whole number of each.
runs:
  - {task: inverted_l_payload, family: ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: inverted_l_payload, family: ppo_linear, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: inverted_l_payload, family: recurrent_ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: inverted_l_payload, family: sac, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}
  - {task: inverted_l_payload, family: td3, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}
  - {task: inverted_l_payload, family: apg, budget: 1.0e+5}

  - {task: inverted_l_impulse, family: ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: inverted_l_impulse, family: ppo_linear, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: inverted_l_impulse, family: recurrent_ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: inverted_l_impulse, family: sac, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}
  - {task: inverted_l_impulse, family: td3, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}

  - {task: beam_impulse, family: ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: beam_impulse, family: ppo_linear, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: beam_impulse, family: recurrent_ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: beam_impulse, family: sac, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}
  - {task: beam_impulse, family: td3, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}

  - {task: amb_unbalance, family: ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: amb_unbalance, family: ppo_linear, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: amb_unbalance, family: recurrent_ppo_1e5, budget: 1.0e+5, eval_freq: 16384, search: {budget: 5.0e+4}}
  - {task: amb_unbalance, family: sac, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}
  - {task: amb_unbalance, family: td3, budget: 1.0e+5, eval_freq: 20000, search: {budget: 2.0e+4, eval_freq: 5000}}
