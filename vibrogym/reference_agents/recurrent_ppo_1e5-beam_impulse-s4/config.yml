vibrogym/ViscoelasticBeam-v1:
  policy: MlpLstmPolicy
  n_envs: 8
  n_timesteps: 100000
  normalize: true
  policy_kwargs:
    net_arch:
    - 64
    lstm_hidden_size: 32
    log_std_init: -1.0
  env_kwargs:
    obs_actions: true
    episode_length_s: 5.0
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_0.00015373
  clip_range: 0.2
  ent_coef: 0.0
