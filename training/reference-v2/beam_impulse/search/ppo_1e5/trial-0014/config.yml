vibrogym/ViscoelasticBeam-v1:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 50000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -0.3118386372482935
  env_kwargs:
    obs_window: 64
    obs_actions: true
    episode_length_s: 5.0
  n_steps: 256
  batch_size: 64
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: lin_0.000139612
  clip_range: 0.2
  ent_coef: 0.0
