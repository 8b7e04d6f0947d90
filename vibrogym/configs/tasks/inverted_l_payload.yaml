# Inverted-L payload adaptation (protocol v2; the paper's experiment, digest section 2).
# v1 had the same training distribution and validation split, so its agents are v2's and
# v3's. v3 (2026-12): LVQ switching's table version 3 (per-class weighting into one common
# closed-loop pole region, docs/adaptive.md) changes that row's scores.
# Learners train on episodes whose payload starts anywhere in 2-8 g or 12-20 g and jumps
# 1-3 times to other such values at random times, with 2-6 impulses of random sign and
# amplitude 0.5-2 mN s; the test split jumps to 9-11 g, which training never draws
# (interpolation), and one scenario has 3 mN s impulses, beyond the trained 2 mN s
# (extrapolation; the env's payload range, 2-20 g, is the training range's hull).
name: inverted_l_payload
version: 3
training_versions: [1, 2, 3]
description: Inverted-L, payload jumps mid-episode (2-20 g); held-out payloads 9-11 g.
env:
  id: vibrogym/InvertedL-v1
  kwargs: {tip_mass: 0.002}
episode_length_s: 10.24              # 2048 samples at 200 Hz
primary_score: cost_ratio
reference: lqg
equal_prior: [lqg_robust, mpc_robust]
bounds: [bound_clairvoyant_lqg, bound_lqr]
normalise_by: bound_clairvoyant_lqg
budgets: [1.0e5, 1.0e6]
# v2 sensor parity: a learner may see its own past commands, as the LQG's observer does
observation: {obs_actions: true}
prior:
  design_model: {tip_mass: 0.002}
  parameters:                        # v2: the training support (what a learner knows)
    tip_mass: [[0.002, 0.008], [0.012, 0.020]]   # kg, at any time
training:
  parameters:
    tip_mass: [[0.002, 0.008], [0.012, 0.020]]
  events:
    payload_changes:
      count: [1, 3]
      time: [0.5, 9.5]
      fields:
        tip_mass: [[0.002, 0.008], [0.012, 0.020]]
    excitation:
      count: [2, 6]
      time: [0.05, 9.5]
      fixed: {kind: impulse}
      fields:
        amplitude: [[-2.0e-3, -0.5e-3], [0.5e-3, 2.0e-3]]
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
validation: {seeds: [100, 101], samples: 6, sample_seed: 20262}
test:
  seeds: [1000, 1001, 1002, 1003, 1004]
  scenarios:
    jump_2_to_10g:
      description: 2 g, 10 g from 2.56 s; impulses 1 mN s at 0.05, 2.61, 5.17 s
      held_out: interpolation
      options:
        tip_mass: 0.002
        payload_changes: [{time: 2.56, tip_mass: 0.010}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
          - {kind: impulse, time: 2.61, amplitude: 1.0e-3}
          - {kind: impulse, time: 5.17, amplitude: 1.0e-3}
    jump_20_to_10g:
      description: 20 g, 10 g from 2.56 s; impulses at 0.05, 2.61, 5.17 s
      held_out: interpolation
      options:
        tip_mass: 0.020
        payload_changes: [{time: 2.56, tip_mass: 0.010}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
          - {kind: impulse, time: 2.61, amplitude: -1.0e-3}
          - {kind: impulse, time: 5.17, amplitude: 1.0e-3}
    jump_2_9_11g:
      description: 2 g, 9 g from 2.56 s, 11 g from 6.0 s; four impulses
      held_out: interpolation
      options:
        tip_mass: 0.002
        payload_changes: [{time: 2.56, tip_mass: 0.009}, {time: 6.0, tip_mass: 0.011}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
          - {kind: impulse, time: 2.61, amplitude: 1.0e-3}
          - {kind: impulse, time: 6.05, amplitude: -1.0e-3}
          - {kind: impulse, time: 8.0, amplitude: 1.0e-3}
    jump_2_to_10g_3mNs:
      description: 2 g, 10 g from 2.56 s; impulses 3 mN s at 0.05, 2.61, 5.17 s (beyond training)
      held_out: extrapolation          # 3 mN s lies above the trained 0.5-2 mN s
      options:
        tip_mass: 0.002
        payload_changes: [{time: 2.56, tip_mass: 0.010}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 3.0e-3}
          - {kind: impulse, time: 2.61, amplitude: -3.0e-3}
          - {kind: impulse, time: 5.17, amplitude: 3.0e-3}
