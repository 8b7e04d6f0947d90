# PPO hyper-parameters (rl-baselines3-zoo format: env id -> block, plus `default`).
# Each env block repeats `default` through the YAML merge key `<<: *default`, so this file
# also works as `python -m rl_zoo3.train --algo ppo --env ID --gym-packages vibrogym -conf <this>`.
# env_kwargs.obs_window: the agents' observation window (the envs' own default stays 1).
# Numbers: PyYAML reads `1e6` as a string; vibrogym accepts that, rl-zoo3 wants `!!float 1e6`.
default: &default
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: !!float 3e5
  normalize: true
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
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
