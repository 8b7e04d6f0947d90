# Quick suite: every baseline on every env, one short episode each, one seed.
# The README's main command (`vibrogym bench --suite quick`); sized to finish in a few
# minutes on 2 CPU cores. Scenario options go unchanged to env.reset(options=...), which
# validates them; "*" stands for every baseline registered for the env; reference_agents/... are the
# committed reference agents (skipped with a note when stable-baselines3 is not installed):
# seed 1 of the agents trained on the protocol's tasks (<family>-<task>-s1, docs/agents.md).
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
    controllers: ["*", reference_agents/ppo_1e5-inverted_l_impulse-s1, reference_agents/sac-inverted_l_impulse-s1, reference_agents/td3-inverted_l_impulse-s1, reference_agents/recurrent_ppo-inverted_l_payload-s1]
    scenarios:
      impulse:
        description: tip impulse 1e-3 N s at 0.05 s, 2 g payload
        options:
          excitation: {kind: impulse, time: 0.05, amplitude: 1.0e-3}

  # Tip impulse on the viscoelastic cantilever (the envs' shared excitation format).
  - env: vibrogym/ViscoelasticBeam-v1
    episode_length_s: 2.0
    controllers: ["*", reference_agents/ppo_1e5-beam_impulse-s1, reference_agents/sac-beam_impulse-s1, reference_agents/td3-beam_impulse-s1]
    scenarios:
      impulse:
        description: tip force impulse at 0.01 s
        options:
          excitation: {kind: impulse, time: 0.01, amplitude: 1.0e-3}

  # AMB spindle with its rig-like internal PD on (open_loop = that PD alone); the other
  # baselines replace it (they cancel it exactly and close their own loop).
  - env: vibrogym/AMBSpindle-v1
    episode_length_s: 0.5
    # no SAC / TD3 agent: those trained on amb_unbalance touch down (refused, docs/agents.md)
    controllers: ["*", reference_agents/ppo_1e5-amb_unbalance-s1]
    scenarios:
      unbalance:
        description: 6000 rpm, unbalance 2e-6 kg m, small random start offset
        options: {name: unbalance}
