vibrogym/InvertedL-v1:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 50000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -0.43262702599243785
  env_kwargs:
    obs_window: 8
    tip_mass: 0.002
    obs_actions: true
    episode_length_s: 10.24
  n_steps: 128
  batch_size: 64
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_0.000458471
  clip_range: 0.2
  ent_coef: 0.0
