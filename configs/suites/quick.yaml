# Quick suite: every baseline on every env, one short episode each, one seed.
# The README's main command (`vibrogym bench --suite quick`); sized to finish in a few
# minutes on 2 CPU cores. Scenario options go unchanged to env.reset(options=...), which
# validates them; "*" stands for every baseline registered for the env.
name: quick
description: Smoke benchmark - every baseline on every env, one impulse response, seed 0.
defaults:
  seeds: [0]
  controllers: ["*"]

jobs:
  # 200 Hz control rate: 2.56 s = 512 samples (the paper's identification window R).
  - env: vibrogym/InvertedL-v0
    env_kwargs: {tip_mass: 0.002}
    episode_length_s: 2.56
    scenarios:
      impulse:
        description: tip impulse 1e-3 N s at 0.05 s, 2 g payload
        options:
          excitation: {kind: impulse, time: 0.05, amplitude: 1.0e-3}

  # Tip impulse on the viscoelastic cantilever (the envs' shared excitation format).
  - env: vibrogym/ViscoelasticBeam-v0
    episode_length_s: 2.0
    scenarios:
      impulse:
        description: tip force impulse at 0.01 s
        options:
          excitation: {kind: impulse, time: 0.01, amplitude: 1.0e-3}

  # Levitated spindle at standstill: release from a start offset.
  # Scenario keys follow issue 4 (start offset, speed, unbalance, force steps); the AMB env
  # validates them.
  - env: vibrogym/AMBSpindle-v0
    episode_length_s: 0.5
    scenarios:
      start_offset:
        description: rotor released 50 um off centre at standstill
        options: {speed_rpm: 0.0, start_offset_m: 5.0e-5}
