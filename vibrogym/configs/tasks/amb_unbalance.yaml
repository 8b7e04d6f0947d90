# AMB spindle over a speed range with unbalance (protocol v2; Balini et al.), with the rig's
# internal PD on (open_loop = that PD alone). Learners train at 1000-4000 or 5000-8000 rpm
# with unbalance 0.5-1.5 or 2.5-4 ug m (any phase) and 0-2 random 4-axis force steps up to
# 1 N; the test split runs at 4500 and 9000 rpm, 2 ug m and a 1.5 N step, never drawn.
name: amb_unbalance
version: 2
training_versions: [1, 2]   # v1: the same training distribution and validation split
description: AMB spindle, unbalance over a speed range; held-out speeds and unbalance.
env:
  id: vibrogym/AMBSpindle-v1
  kwargs: {}
episode_length_s: 0.5                # 1250 samples at 2.5 kHz
primary_score: cost_ratio
reference: lqg_amb                   # the LQG on the linearised design model at the tachometer speed
equal_prior: robust_unbalance        # best LQG / H-inf / PD + synchronous compensator over the prior
bounds: [bound_amb_clairvoyant]      # LQG at the true speed + exact feed-forward of the true forces
normalise_by: bound_amb_clairvoyant
budgets: [1.0e5, 1.0e6]
# v2 sensor parity: a learner reads the tachometer, as the synchronous compensators do
observation: {obs_speed: true}
prior:
  design_model: {speed_rpm: 0.0}     # env.design_model(speed_rpm=...): the linearised plant
  parameters:                        # v2: the training support (what a learner knows)
    speed_rpm: [[1000.0, 4000.0], [5000.0, 8000.0]]          # rpm
    unbalance_kg_m: [[0.5e-6, 1.5e-6], [2.5e-6, 4.0e-6]]     # kg m
training:
  parameters:
    speed_rpm: [[1000.0, 4000.0], [5000.0, 8000.0]]
    unbalance_kg_m: [[0.5e-6, 1.5e-6], [2.5e-6, 4.0e-6]]
    unbalance_phase: [-3.141592653589793, 3.141592653589793]
  fixed:
    start_offset_std: 5.0e-6
  events:
    force_steps:
      count: [0, 2]
      time: [0.05, 0.45]
      fields:
        force: {size: 4, support: [-1.0, 1.0]}
tuning:                              # protocol v2: selected on the validation split
  # widened where a run of 2026-12-22 selected an edge point (three times for the LQGs: their
  # validation score keeps falling with R; H-infinity's peak sensitivity stops at 1.05 > 1)
  lqg_amb: {control_weight_scale: [0.0001, 0.0003, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0,
                                   3.0, 10.0]}
  lqg_unbalance: {control_weight_scale: [0.0003, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0],
                  mu: [0.0003, 0.001, 0.003, 0.01]}
  hinf: {bandwidth_rad_s: [60.0, 120.0, 240.0, 480.0], max_sensitivity: [1.05, 1.1, 1.2, 1.5]}
  hinf_unbalance: {mu: [0.003, 0.01, 0.03]}
  pd_unbalance: {mu: [0.003, 0.01, 0.03]}
  pid: {kp: [1250.0, 2500.0, 5000.0], kd: [5.0, 10.0, 20.0, 40.0]}
  robust_unbalance: {criterion: [mean, worst]}
  hammerstein_inverse: {kp: [27000.0, 54000.0, 108000.0, 216000.0]}
  hammerstein_integrating: {kp: [27000.0, 54000.0, 108000.0, 216000.0]}
validation: {seeds: [100, 101], samples: 6, sample_seed: 20264}
test:
  seeds: [1000, 1001, 1002, 1003, 1004]
  scenarios:
    unbalance_4500rpm:
      description: 2 ug m unbalance at 4500 rpm (held-out speed and unbalance)
      held_out: interpolation
      options: {speed_rpm: 4500.0, unbalance_kg_m: 2.0e-6, unbalance_phase: 0.0,
                start_offset_std: 5.0e-6, force_steps: []}
    unbalance_9000rpm:
      description: 2 ug m unbalance at 9000 rpm (extrapolated speed)
      held_out: extrapolation          # above the trained 8000 rpm
      options: {speed_rpm: 9000.0, unbalance_kg_m: 2.0e-6, unbalance_phase: 0.0,
                start_offset_std: 5.0e-6, force_steps: []}
    unbalance_step_6000rpm:
      description: 2 ug m at 6000 rpm, 1.5 N vertical step at both bearings at 0.25 s
      held_out: extrapolation          # a 1.5 N step, above the trained 1 N
      options:
        speed_rpm: 6000.0
        unbalance_kg_m: 2.0e-6
        unbalance_phase: 0.0
        start_offset_std: 5.0e-6
        force_steps: [{time: 0.25, force: [0.0, 0.0, -1.5, -1.5]}]
