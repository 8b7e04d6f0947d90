vibrogym/InvertedL-v1:
  policy: linear
  n_envs: 16
  n_timesteps: 100000
  normalize: false
  policy_kwargs:
    action_window: 4
  env_kwargs:
    obs_window: 8
    tip_mass: 0.002
    obs_actions: true
    episode_length_s: 10.24
  learning_rate: lin_0.0650977
  horizon: 128
  max_grad_norm: 2.0
