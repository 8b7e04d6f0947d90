# Recurrent PPO (sb3-contrib, LSTM policy) hyper-parameters (rl-baselines3-zoo format, see
# ppo.yml). The inverted-L block trains on the payload-change scenario, where memory lets
# the policy adapt to the new payload.
default: &default
  policy: MlpLstmPolicy
  n_envs: 8
  n_timesteps: !!float 3e5
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64]
    lstm_hidden_size: 32
    log_std_init: -1.0

vibrogym/InvertedL-v1:
  <<: *default
  env_kwargs:
    scenario: payload_change_10g

vibrogym/ViscoelasticBeam-v1:
  <<: *default

vibrogym/AMBSpindle-v1:
  <<: *default
