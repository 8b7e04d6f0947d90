# Linear-policy PPO (rl-baselines3-zoo format, see ppo.yml): the actor is one affine layer
# on the normalised observation window (net_arch pi: [], no hidden layer; the critic keeps
# its 64-64 MLP), so the deployed controller is a linear FIR filter of the last obs_window
# samples (plus its bias, folded to zero at rest: docs/agents.md). Train with
# `vibrogym train --algo ppo --config vibrogym/configs/agents/ppo_linear.yml`.
default: &default
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: !!float 1e5
  normalize: true
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_1e-3  # validation, inverted_l_payload, 1e5 steps, 1 seed: 3e-4 0.235, 1e-3 0.181, 3e-3 0.199
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [], vf: [64, 64]}
    log_std_init: -1.0

vibrogym/InvertedL-v1:
  <<: *default
  env_kwargs:
    obs_window: 8  # issue 13: benchmarks/obs_window_fit.py, docs/protocol_baselines.md

vibrogym/ViscoelasticBeam-v1:
  <<: *default
  env_kwargs:
    obs_window: 64  # issue 13: benchmarks/obs_window_fit.py, docs/protocol_baselines.md

vibrogym/AMBSpindle-v1:
  <<: *default
  env_kwargs:
    obs_window: 8  # issue 13: benchmarks/obs_window_fit.py, docs/protocol_baselines.md
