# Analytic policy gradient (vibrogym.agents.apg): back-propagation through the torch backend
# over a task's training distribution (`vibrogym train --algo apg --task NAME`). Same format
# as ppo.yml (env id -> block, `default` merged under it); the keys:
#   policy          linear (ARX output feedback) | mlp
#   n_envs          parallel copies of the torch vector env
#   n_timesteps     budget in env steps, all copies together (the tasks declare 1e5 and 1e6)
#   learning_rate   Adam's step size (a number or lin_<x>)
#   horizon         env steps per truncated back-propagation window
#   max_grad_norm   gradient-norm clip per update
#   policy_kwargs   action_window (past actions fed back), squash (tanh | clip);
#                   mlp only: net_arch, activation_fn
#   env_kwargs      obs_window: the history the policy sees (the task's kwargs override)
# normalize must stay false: the envs' observations are already scaled.
# Measured on this machine (docs/agents.md, "APG"): 1e5 steps train in about 1.5 min.
default: &default
  policy: linear
  n_envs: 16
  n_timesteps: !!float 1e5
  normalize: false
  learning_rate: lin_3e-2
  horizon: 64
  max_grad_norm: 1.0
  policy_kwargs:
    action_window: 8

vibrogym/InvertedL-v1:
  <<: *default
  env_kwargs:
    obs_window: 8

vibrogym/ViscoelasticBeam-v1:
  <<: *default
  # the first mode is at 2.9 Hz (1 kHz control): windows of 1 s (3 periods); 64 ms windows
  # and Adam steps of 3e-3 on a 64-sample window drove the loop unstable (docs/agents.md)
  n_envs: 4
  n_timesteps: !!float 2e5
  learning_rate: 1.0e-3
  horizon: 1000
  env_kwargs:
    obs_window: 8

vibrogym/AMBSpindle-v1:
  <<: *default
  learning_rate: 3.0e-3  # lin_3e-2 untried here; 3e-3 levitates through the test split
  env_kwargs:
    obs_window: 8
