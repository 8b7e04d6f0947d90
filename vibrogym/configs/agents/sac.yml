# SAC hyper-parameters (rl-baselines3-zoo format, see ppo.yml).
# Replay ratio at rl-baselines3-zoo's level for continuous control (its MuJoCo / PyBullet
# blocks: train_freq 1, gradient_steps 1, learning_starts 10000 of 1e6): one gradient step
# per env step (4 copies: 4 gradient steps per vector step), learning_starts 5000 of the
# 1e5 budget. The lower entropy target (-6 instead of -dim(A) = -2) and lr 1e-3 are kept
# from the earlier tuning on InvertedL-v1 (there SB3's defaults stayed near the open loop).
default: &default
  policy: MlpPolicy
  n_envs: 4
  n_timesteps: !!float 1e5
  normalize: true
  learning_rate: !!float 1e-3
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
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
