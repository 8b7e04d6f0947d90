# Quick suite: every baseline on every env, one short episode each, one seed.
# The README's main command (`vibrogym bench --suite quick`); sized to finish in a few
# minutes on 2 CPU cores. Scenario options go unchanged to env.reset(options=...), which
# validates them; "*" stands for every baseline registered for the env; reference_agents/... are the
# committed reference agents (skipped with a note when stable-baselines3 is not installed).
name: quick
description: Smoke benchmark - every baseline on every env, one impulse response, seed 0.
defaults:
  seeds: [0]
  controllers: ["*"]

jobs:
  # 200 Hz control rate: 2.56 s = 512 samples (the paper's identification window R).
  - env: vibrogym/InvertedL-v1
    env_kwargs: {tip_mass: 0.002}
    episode_length_s: 2.56
    controllers: ["*", reference_agents/ppo-InvertedL-v1, reference_agents/sac-InvertedL-v1, reference_agents/td3-InvertedL-v1, reference_agents/recurrent_ppo-InvertedL-v1]
    scenarios:
      impulse:
        description: tip impulse 1e-3 N s at 0.05 s, 2 g payload
        options:
          excitation: {kind: impulse, time: 0.05, amplitude: 1.0e-3}

  # Tip impulse on the viscoelastic cantilever (the envs' shared excitation format).
  - env: vibrogym/ViscoelasticBeam-v1
    episode_length_s: 2.0
    controllers: ["*", reference_agents/ppo-ViscoelasticBeam-v1, reference_agents/sac-ViscoelasticBeam-v1, reference_agents/td3-ViscoelasticBeam-v1]
    scenarios:
      impulse:
        description: tip force impulse at 0.01 s
        options:
          excitation: {kind: impulse, time: 0.01, amplitude: 1.0e-3}

  # AMB spindle with its rig-like internal PD on (open_loop = that PD alone); the other
  # baselines replace it (they cancel it exactly and close their own loop).
  - env: vibrogym/AMBSpindle-v1
    episode_length_s: 0.5
    controllers: ["*", reference_agents/ppo-AMBSpindle-v1, reference_agents/sac-AMBSpindle-v1, reference_agents/td3-AMBSpindle-v1]
    scenarios:
      unbalance:
        description: 6000 rpm, unbalance 2e-6 kg m, small random start offset
        options: {name: unbalance}
