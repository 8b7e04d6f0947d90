# TD3 hyper-parameters (rl-baselines3-zoo format, see ppo.yml).
# rl-baselines3-zoo's TD3 blocks for continuous control (MuJoCo / PyBullet): train_freq 1,
# gradient_steps 1 (one update per env step; 4 copies: 4 per vector step), learning_starts
# 10000 of 1e6 (here 5000 of the 1e5 budget), Gaussian action noise std 0.1, lr 1e-3.
default: &default
  policy: MlpPolicy
  n_envs: 4
  n_timesteps: !!float 1e5
  normalize: true
  learning_rate: !!float 1e-3
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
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
