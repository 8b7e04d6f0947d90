# TD3 hyper-parameters (rl-baselines3-zoo format, see ppo.yml).
default: &default
  policy: MlpPolicy
  n_envs: 4
  n_timesteps: !!float 1e5
  normalize: true
  learning_rate: !!float 1e-3
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.99
  train_freq: 8
  gradient_steps: 2
  noise_type: normal
  noise_std: 0.1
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
