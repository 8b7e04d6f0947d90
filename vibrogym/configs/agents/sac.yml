# SAC hyper-parameters (rl-baselines3-zoo format, see ppo.yml).
# On InvertedL-v1, SB3's defaults-like setting (lr 3e-4, 2 gradient steps per 32 env steps,
# target entropy -dim(A) = -2) stayed near the open loop after 1e5 steps (return -4.12 vs
# -4.455); a lower entropy target and 4x the gradient steps reach about -2.5 in 2e4 steps.
default: &default
  policy: MlpPolicy
  n_envs: 4
  n_timesteps: !!float 1e5
  normalize: true
  learning_rate: !!float 1e-3
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 8
  gradient_steps: 8
  ent_coef: auto
  target_entropy: -6.0
  policy_kwargs:
    net_arch: [64, 64]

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
