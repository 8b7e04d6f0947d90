# Inverted-L frame, tip impulses, payload and limb lengths near nominal (protocol v2;
# v1 had the same training distribution and validation split, so its agents are v2's and
# v3's; v3, 2026-12: LVQ switching's table version 3 changes that row's scores).
# Learners train on random impulse trains (1-4 impulses, random times and signs, amplitudes
# 0.2-0.8 or 1.2-3 mN s) on frames of 96-100 mm limbs with 2-4 g payloads; the test split
# uses the 1 mN s amplitude that training never draws, and a 92 mm vertical limb.
name: inverted_l_impulse
version: 3
training_versions: [1, 2, 3]
description: Inverted-L, suppress tip impulses; held-out impulse amplitude and limb length.
env:
  id: vibrogym/InvertedL-v1
  kwargs: {tip_mass: 0.002}          # the nominal configuration (100/100 mm limbs, 2 g)
episode_length_s: 5.12               # 1024 samples at 200 Hz
primary_score: cost_ratio
reference: lqg
equal_prior: [lqg_robust, mpc_robust]
bounds: [bound_clairvoyant_lqg, bound_lqr]
normalise_by: bound_clairvoyant_lqg
budgets: [1.0e5, 1.0e6]
# v2 sensor parity: a learner may see its own past commands, as the LQG's observer does
observation: {obs_actions: true}
prior:
  design_model: {tip_mass: 0.002}    # env.design_model(tip_mass=0.002): 2 modes, nominal frame
  parameters:                        # v2: the training support (what a learner knows)
    tip_mass: [0.002, 0.004]         # kg
    vertical_length: [0.096, 0.100]  # m
    horizontal_length: [0.096, 0.100]
training:
  parameters:
    tip_mass: [0.002, 0.004]
    vertical_length: [0.096, 0.100]
    horizontal_length: [0.096, 0.100]
  events:
    excitation:
      count: [1, 4]
      time: [0.05, 4.5]
      fixed: {kind: impulse}
      fields:
        amplitude: [[-3.0e-3, -1.2e-3], [-0.8e-3, -0.2e-3], [0.2e-3, 0.8e-3], [1.2e-3, 3.0e-3]]
tuning:                              # protocol v2: selected on the validation split
  # control_weight_scale multiplies the published design weight 32 R (lqg, lqg_robust;
  # 1/32 = the reward's own R) or the reward's R (mpc, mpc_robust). Grids widened where the
  # first run of 2026-12-22 selected an edge point (lqg: 1/32 and 0.3 V; pole placement:
  # damping 0.2; rate feedback: margin 1.5; a second run: mpc 0.1 V), so no selection sits
  # on an edge it could cross (rate feedback scores alike at every margin: ties go first).
  lqg: {control_weight_scale: [0.0078125, 0.015625, 0.03125, 0.0625, 0.125, 0.25, 1.0],
        sensor_std: [0.03, 0.1, 0.3, 1.0]}
  lqg_robust: {control_weight_scale: [0.0078125, 0.015625, 0.03125, 0.125],
               sensor_std: [0.03, 0.1, 0.3, 1.0]}
  pole_placement: {damping: [0.05, 0.1, 0.2, 0.3, 0.4], observer_speedup: [0.5, 1.0]}
  alqg: {rho: [0.03125, 0.125, 0.5, 1.0]}
  rate_feedback: {gain_margin: [1.1, 1.5, 3.0]}
  mpc: {control_weight_scale: [0.25, 0.5, 1.0, 2.0], horizon: [10, 20],
        sensor_std: [0.03, 0.1, 0.3]}
  mpc_robust: {control_weight_scale: [0.25, 0.5, 1.0, 2.0], horizon: [10, 20],
               sensor_std: [0.03, 0.1, 0.3]}
validation: {seeds: [100, 101], samples: 6, sample_seed: 20261}
test:
  seeds: [1000, 1001, 1002, 1003, 1004]
  scenarios:
    impulse_1mNs:
      description: 1 mN s tip impulse at 0.05 s, nominal frame (held-out amplitude)
      held_out: interpolation          # 1 mN s lies in the gap 0.8-1.2 mN s
      options:
        tip_mass: 0.002
        vertical_length: 0.100
        horizontal_length: 0.100
        excitation: [{kind: impulse, time: 0.05, amplitude: 1.0e-3}]
    impulse_pair:
      description: -1 mN s at 0.05 s, +1 mN s at 2.56 s, 3 g payload
      held_out: interpolation
      options:
        tip_mass: 0.003
        vertical_length: 0.100
        horizontal_length: 0.100
        excitation:
          - {kind: impulse, time: 0.05, amplitude: -1.0e-3}
          - {kind: impulse, time: 2.56, amplitude: 1.0e-3}
    short_vertical:
      description: 1 mN s at 0.05 s on a 92 mm vertical limb (held-out length)
      held_out: extrapolation          # 92 mm lies below the trained 96-100 mm
      options:
        tip_mass: 0.002
        vertical_length: 0.092
        horizontal_length: 0.100
        excitation: [{kind: impulse, time: 0.05, amplitude: 1.0e-3}]
