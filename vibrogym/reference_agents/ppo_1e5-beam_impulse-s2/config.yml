vibrogym/ViscoelasticBeam-v1:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 100000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -0.5911351916390433
  env_kwargs:
    obs_window: 64
    obs_actions: true
    episode_length_s: 5.0
  n_steps: 256
  batch_size: 64
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_0.000221144
  clip_range: 0.2
  ent_coef: 0.0
