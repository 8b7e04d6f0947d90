vibrogym/AMBSpindle-v1:
  policy: MlpLstmPolicy
  n_envs: 8
  n_timesteps: 50000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    lstm_hidden_size: 64
    log_std_init: -1.0
  env_kwargs:
    obs_speed: true
    episode_length_s: 0.5
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_0.00273885
  clip_range: 0.2
  ent_coef: 0.0
