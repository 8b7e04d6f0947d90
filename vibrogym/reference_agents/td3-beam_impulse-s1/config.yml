vibrogym/ViscoelasticBeam-v1:
  policy: MlpPolicy
  n_envs: 4
  n_timesteps: 10000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    - 64
  env_kwargs:
    obs_window: 64
    episode_length_s: 5.0
  learning_rate: 0.001
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
  noise_type: normal
  noise_std: 0.1
