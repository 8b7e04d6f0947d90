# Standard suite: the leaderboard. Five seeds per job; the paper experiments.
# Scenario options go unchanged to env.reset(options=...), which validates them.
# "*" stands for every baseline registered for the env; labelled variants follow it;
# reference_agents/<family>-<task>-s1: seed 1 of the protocol's task agents (docs/agents.md).
name: standard
description: Leaderboard suite - impulse, random and payload-change scenarios, 5 seeds.
defaults:
  seeds: [0, 1, 2, 3, 4]
  controllers: ["*"]

jobs:
  # Inverted-L (Kumar et al.): controllers designed for the 2 g nominal payload.
  - env: vibrogym/InvertedL-v1
    env_kwargs: {tip_mass: 0.002}
    episode_length_s: 10.24          # 2048 samples at 200 Hz
    controllers: ["*", reference_agents/ppo_1e5-inverted_l_impulse-s1, reference_agents/sac-inverted_l_impulse-s1, reference_agents/td3-inverted_l_impulse-s1, reference_agents/recurrent_ppo-inverted_l_payload-s1]
    scenarios:
      impulse:
        description: tip impulse 1e-3 N s at 0.05 s, 2 g payload
        options:
          excitation: {kind: impulse, time: 0.05, amplitude: 1.0e-3}
      random:
        description: band-limited random tip force (80 Hz), 2 g payload
        options:
          excitation: {kind: random, start: 0.0, stop: 10.24, std: 5.0e-3, cutoff_hz: 80.0}
      # The paper's experiment (digest section 2): designed for 2 g; the payload becomes
      # 10 g (20 g) at 2.56 s (R = 512 samples); the structure is excited right after the
      # change and again R samples later, when an adaptive controller has re-identified.
      # Settling time and modal amplitudes are taken after the last excitation (5.17 s).
      payload_change_10g:
        description: 2 g design; payload 10 g at 2.56 s; impulses at 0.05, 2.61, 5.17 s
        options:
          tip_mass: 0.002
          payload_changes: [{time: 2.56, tip_mass: 0.010}]
          excitation:
            - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
            - {kind: impulse, time: 2.61, amplitude: 1.0e-3}
            - {kind: impulse, time: 5.17, amplitude: 1.0e-3}
      payload_change_20g:
        description: 2 g design; payload 20 g at 2.56 s; impulses at 0.05, 2.61, 5.17 s
        options:
          tip_mass: 0.002
          payload_changes: [{time: 2.56, tip_mass: 0.020}]
          excitation:
            - {kind: impulse, time: 0.05, amplitude: 1.0e-3}
            - {kind: impulse, time: 2.61, amplitude: 1.0e-3}
            - {kind: impulse, time: 5.17, amplitude: 1.0e-3}

  # Viscoelastic beam (thesis ch. 5.3): LQG designed on each finite-order design model and
  # evaluated on the converged simulation - the model-accuracy study. The design-model
  # option is passed to env.design_model(**options) by the lqg baseline; plain `lqg` is
  # the Method 1 design (the env's default design model).
  - env: vibrogym/ViscoelasticBeam-v1
    episode_length_s: 5.0
    controllers:
      - "*"
      - {baseline: lqg, label: lqg_method2, options: {model: method2}}
      - {baseline: lqg, label: lqg_subspace, options: {model: subspace}}
      - reference_agents/ppo_1e5-beam_impulse-s1
      - reference_agents/sac-beam_impulse-s1
      - reference_agents/td3-beam_impulse-s1
    scenarios:
      impulse:
        description: tip force impulse at 0.01 s
        options:
          excitation: {kind: impulse, time: 0.01, amplitude: 1.0e-3}
      initial_deflection:
        description: released from a static tip deflection
        options:
          excitation: {kind: initial_deflection, amplitude: 1.0e-3}
      random:
        description: band-limited random tip force
        options:
          excitation: {kind: random, start: 0.0, stop: 5.0, std: 1.0e-2, cutoff_hz: 50.0}

  # AMB spindle (Balini et al.) with its rig-like internal PD on: open_loop is that PD
  # alone; the other baselines cancel it exactly and close their own loop.
  - env: vibrogym/AMBSpindle-v1
    episode_length_s: 1.0
    # no SAC / TD3 agent: those trained on amb_unbalance touch down (refused, docs/agents.md)
    controllers: ["*", reference_agents/ppo_1e5-amb_unbalance-s1]
    scenarios:
      offset:
        description: released 50-100 um off centre at standstill
        options: {name: offset}
      force_step:
        description: 1 N vertical force step at both bearings at 0.1 s
        options: {name: force_step}
      unbalance_3000rpm:
        description: synchronous unbalance 2e-6 kg m at 3000 rpm
        options: {name: unbalance, speed_rpm: 3000.0}
      unbalance_9000rpm:
        description: synchronous unbalance 2e-6 kg m at 9000 rpm
        options: {name: unbalance, speed_rpm: 9000.0}
