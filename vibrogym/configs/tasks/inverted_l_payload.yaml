# Inverted-L payload adaptation (protocol v1; the paper's experiment, digest section 2).
# Learners train on episodes whose payload starts anywhere in 2-8 g or 12-20 g and jumps
# 1-3 times to other such values at random times, with 2-6 impulses of random sign and
# amplitude 0.5-2 mN s; the test split jumps to 9-11 g, which training never draws.
name: inverted_l_payload
version: 1
description: Inverted-L, payload jumps mid-episode (2-20 g); held-out payloads 9-11 g.
env:
  id: vibrogym/InvertedL-v1
  kwargs: {tip_mass: 0.002}
episode_length_s: 10.24              # 2048 samples at 200 Hz
primary_score: cost_ratio
reference: lqg
equal_prior: lqg_robust
bounds: [bound_clairvoyant_lqg, bound_lqr]
normalise_by: bound_clairvoyant_lqg
budgets: [1.0e5, 1.0e6]
prior:
  design_model: {tip_mass: 0.002}
  parameters:
    tip_mass: [0.002, 0.020]         # kg: any payload in the paper's range, at any time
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
validation: {seeds: [100, 101], samples: 6, sample_seed: 20262}
test:
  seeds: [1000, 1001, 1002, 1003, 1004]
  scenarios:
    jump_2_to_10g:
      description: 2 g, 10 g from 2.56 s; impulses 1 mN s at 0.05, 2.61, 5.17 s
      options:
        tip_mass: 0.002
        payload_changes: [{time: 2.56, tip_mass: 0.010}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
          - {kind: impulse, time: 2.61, amplitude: 1.0e-3}
          - {kind: impulse, time: 5.17, amplitude: 1.0e-3}
    jump_20_to_10g:
      description: 20 g, 10 g from 2.56 s; impulses at 0.05, 2.61, 5.17 s
      options:
        tip_mass: 0.020
        payload_changes: [{time: 2.56, tip_mass: 0.010}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
          - {kind: impulse, time: 2.61, amplitude: -1.0e-3}
          - {kind: impulse, time: 5.17, amplitude: 1.0e-3}
    jump_2_9_11g:
      description: 2 g, 9 g from 2.56 s, 11 g from 6.0 s; four impulses
      options:
        tip_mass: 0.002
        payload_changes: [{time: 2.56, tip_mass: 0.009}, {time: 6.0, tip_mass: 0.011}]
        excitation:
          - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
          - {kind: impulse, time: 2.61, amplitude: 1.0e-3}
          - {kind: impulse, time: 6.05, amplitude: -1.0e-3}
          - {kind: impulse, time: 8.0, amplitude: 1.0e-3}
