# Viscoelastic cantilever (thesis ch. 5.3), protocol v2 (v1: same training and validation). Learners train on 1-4 tip impulses
# of random sign and amplitude 0.2-2 mN s at random times; the test split uses 3 mN s (the
# env's default impulse, about 5 mm of tip amplitude) and a released static deflection,
# neither of which training produces. Designers get the order-6 Method 1 model only.
name: beam_impulse
version: 2
training_versions: [1, 2]
description: Viscoelastic beam, tip impulses; held-out amplitude and initial deflection.
env:
  id: vibrogym/ViscoelasticBeam-v1
  kwargs: {}
episode_length_s: 5.0                # 5000 samples at 1 kHz
primary_score: cost_ratio
reference: lqg
bounds: [bound_clairvoyant_lqg, bound_lqr]
normalise_by: bound_clairvoyant_lqg
budgets: [1.0e5, 1.0e6]
# v2 sensor parity: a learner may see its own past commands, as the LQG's observer does
observation: {obs_actions: true}
prior:
  design_model: {model: method1}     # the reduced model; never the simulation model
  parameters: {}                     # the beam has no uncertain parameter in this task
training:
  events:
    excitation:
      count: [1, 4]
      time: [0.05, 4.5]
      fixed: {kind: impulse}
      fields:
        amplitude: [[-2.0e-3, -0.2e-3], [0.2e-3, 2.0e-3]]
tuning:                              # protocol v2: selected on the validation split
  # widened where a run selected an edge (first run: lqg 3 microstrain, mpc horizon 10;
  # second: lqg 1, mpc 3 microstrain)
  lqg: {control_weight_scale: [0.25, 0.5, 1.0, 2.0, 4.0], sensor_std: [0.3, 1.0, 3.0, 10.0]}
  lqg_robust: {criterion: [mean, worst]}
  rate_feedback: {gain_margin: [2.0, 3.0, 6.0]}
  mpc: {control_weight_scale: [0.5, 1.0, 2.0, 4.0], horizon: [5, 10, 20], sensor_std: [1.0, 3.0]}
validation: {seeds: [100, 101], samples: 6, sample_seed: 20263}
test:
  seeds: [1000, 1001, 1002, 1003, 1004]
  scenarios:
    impulse_3mNs:
      description: 3 mN s tip impulse at 0.05 s (held-out amplitude)
      held_out: extrapolation          # 3 mN s lies above the trained 2 mN s
      options:
        excitation: [{kind: impulse, time: 0.05, amplitude: 3.0e-3}]
    impulse_pair:
      description: -3 mN s at 0.05 s, +2.5 mN s at 2.5 s
      held_out: extrapolation
      options:
        excitation:
          - {kind: impulse, time: 0.05, amplitude: -3.0e-3}
          - {kind: impulse, time: 2.5, amplitude: 2.5e-3}
    initial_deflection:
      description: released from a 10 mm static tip deflection (held-out kind)
      held_out: extrapolation          # an excitation kind training never produces
      options:
        excitation: [{kind: initial_deflection, amplitude: 0.01}]
