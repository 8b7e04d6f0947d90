# Training plan of the reference agents (issue 18), run by
#   nice -n 10 python benchmarks/train_reference_agents.py [--plan this file] [--only TASK]
# One entry per (task, family): the agent config (vibrogym/configs/agents/<file>), the
# budget in env steps, the seeds, the evaluation period (validation checkpoints) and
# optional algorithm overrides. Runs are trained one after another in the listed order,
# into runs/reference/<task>/<family>.s<seed>/; a finished run (agent.json and
# learning_curve.json present) is skipped, so the script resumes.
#
# Budgets (first round, 2026-12-21 morning): the 2 cores were shared with four other jobs
# (load 7-8, this nice-10 process got about 20 % of one core), so the PPO-family rows of
# inverted_l_payload ran 5e4 env steps (half the task's first budget; PPO rounds up to whole
# rollouts: 51200); SAC / TD3 keep a replay ratio of 1 (one gradient step per env step) and
# run 1e4 env steps (learning_starts 1000, 9e3 updates); recurrent PPO 2.5e4 (an LSTM
# update costs more). Second round (afternoon, nothing else running, two plans at once, one
# per core: `--only inverted_l_payload` on one): PPO at the first budget 1e5 on every task,
# linear PPO at 1e5 (retrained, learning rate 1e-3), the second budget 1e6 for PPO on the
# payload task, and every family on the other three tasks.
output: runs/reference
runs:
  # (ppo_linear: first run at 5e4 steps with learning rate 3e-4, test 0.700; retrained on
  # 2026-12-21 at 1e5 steps with 1e-3, see ppo_linear.yml)
  - {task: inverted_l_payload, family: ppo_linear, algo: ppo, config: ppo_linear.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_payload, family: ppo, algo: ppo, config: ppo.yml,
     steps: 5.0e+4, eval_freq: 8192, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_payload, family: recurrent_ppo, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 2.5e+4, eval_freq: 8192, seeds: [1, 2, 3]}
  - {task: inverted_l_payload, family: td3, algo: td3, config: td3.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1], overrides: {learning_starts: 1000}}
  - {task: inverted_l_payload, family: sac, algo: sac, config: sac.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1], overrides: {learning_starts: 1000}}
  - {task: inverted_l_payload, family: td3, algo: td3, config: td3.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [2, 3], overrides: {learning_starts: 1000}}
  - {task: inverted_l_payload, family: sac, algo: sac, config: sac.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [2, 3], overrides: {learning_starts: 1000}}
  - {task: inverted_l_payload, family: recurrent_ppo, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 2.5e+4, eval_freq: 8192, seeds: [4, 5]}
  # 2026-12-21, nothing else running: PPO at the task's first declared budget (1e5 env
  # steps; 5e4 above), its own family so the board shows both budgets
  - {task: inverted_l_payload, family: ppo_1e5, algo: ppo, config: ppo.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  # 2026-12-21 (second session): the other three tasks, one training process at a time on
  # one of the two cores. PPO at the first declared budget first (the rows the board needs
  # most), then recurrent PPO, linear PPO, SAC / TD3 (replay ratio 1, 1e4 env steps).
  - {task: inverted_l_impulse, family: ppo_1e5, algo: ppo, config: ppo.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: beam_impulse, family: ppo_1e5, algo: ppo, config: ppo.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: amb_unbalance, family: ppo_1e5, algo: ppo, config: ppo.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_impulse, family: recurrent_ppo, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 2.5e+4, eval_freq: 8192, seeds: [1, 2, 3, 4, 5]}
  - {task: beam_impulse, family: recurrent_ppo, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 2.5e+4, eval_freq: 8192, seeds: [1, 2, 3, 4, 5]}
  - {task: amb_unbalance, family: recurrent_ppo, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 2.5e+4, eval_freq: 8192, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_impulse, family: ppo_linear, algo: ppo, config: ppo_linear.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: beam_impulse, family: ppo_linear, algo: ppo, config: ppo_linear.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: amb_unbalance, family: ppo_linear, algo: ppo, config: ppo_linear.yml,
     steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_impulse, family: sac, algo: sac, config: sac.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1, 2, 3], overrides: {learning_starts: 1000}}
  - {task: inverted_l_impulse, family: td3, algo: td3, config: td3.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1, 2, 3], overrides: {learning_starts: 1000}}
  - {task: beam_impulse, family: sac, algo: sac, config: sac.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1, 2, 3], overrides: {learning_starts: 1000}}
  - {task: beam_impulse, family: td3, algo: td3, config: td3.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1, 2, 3], overrides: {learning_starts: 1000}}
  - {task: amb_unbalance, family: sac, algo: sac, config: sac.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1, 2, 3], overrides: {learning_starts: 1000}}
  - {task: amb_unbalance, family: td3, algo: td3, config: td3.yml,
     steps: 1.0e+4, eval_freq: 2000, seeds: [1, 2, 3], overrides: {learning_starts: 1000}}
  # the task's second declared budget, 1e6 env steps, on the payload task only (the other
  # core's share of the session)
  - {task: inverted_l_payload, family: ppo_1e6, algo: ppo, config: ppo.yml,
     steps: 1.0e+6, eval_freq: 65536, seeds: [1, 2, 3, 4, 5]}
  # recurrent PPO at the first declared budget (1e5) on the inverted-L tasks: at 2.5e4 its
  # validation curves are still falling, and the suite's one-seed recurrent PPO (3e5 steps,
  # default scenario) scores 0.165 on inverted_l_impulse (own family: both budgets shown)
  - {task: inverted_l_impulse, family: recurrent_ppo_1e5, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
  - {task: inverted_l_payload, family: recurrent_ppo_1e5, algo: recurrent_ppo,
     config: recurrent_ppo.yml, steps: 1.0e+5, eval_freq: 16384, seeds: [1, 2, 3, 4, 5]}
