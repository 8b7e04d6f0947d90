# Training plan of the reference agents (issue 18), run by
#   nice -n 10 python benchmarks/train_reference_agents.py [--plan this file] [--only TASK]
# One entry per (task, family): the agent config (vibrogym/configs/agents/<file>), the
# budget in env steps, the seeds, the evaluation period (validation checkpoints) and
# optional algorithm overrides. Runs are trained one after another in the listed order,
# into runs/reference/<task>/<family>.s<seed>/; a finished run (agent.json and
# learning_curve.json present) is skipped, so the script resumes.
#
# Budgets (2 CPU cores shared with other jobs, one training process): PPO-family rows at
# the task's first budget 1e5; SAC / TD3 at a replay ratio of 1 cost 14-24 ms per gradient
# step here (under load), so 1e5 updates (25-40 min per run) do not fit: they run 1.5e4 env
# steps (learning_starts 1500, 1.35e4 updates). The second budget 1e6 is not run.
output: runs/reference
runs:
  - {task: inverted_l_payload, family: ppo, algo: ppo, config: ppo.yml,
     steps: 1.0e+5, eval_freq: 12288, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_payload, family: ppo_linear, algo: ppo, config: ppo_linear.yml,
     steps: 1.0e+5, eval_freq: 12288, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_payload, family: td3, algo: td3, config: td3.yml,
     steps: 1.5e+4, eval_freq: 3000, seeds: [1, 2, 3], overrides: {learning_starts: 1500}}
  - {task: inverted_l_payload, family: sac, algo: sac, config: sac.yml,
     steps: 1.5e+4, eval_freq: 3000, seeds: [1, 2, 3], overrides: {learning_starts: 1500}}
  - {task: inverted_l_payload, family: recurrent_ppo, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 5.0e+4, eval_freq: 8192, seeds: [1, 2, 3, 4, 5]}
