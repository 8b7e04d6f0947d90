vibrogym/AMBSpindle-v1:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 50000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -1.5902353165432865
  env_kwargs:
    obs_window: 8
    obs_speed: true
    episode_length_s: 0.5
  n_steps: 256
  batch_size: 256
  n_epochs: 20
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: lin_0.000679334
  clip_range: 0.2
  ent_coef: 0.0
