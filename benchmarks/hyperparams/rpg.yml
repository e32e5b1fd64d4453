# R-PG hyperparameters, laid out as rl-zoo3's files: one entry per environment id, constructor
# keywords of sb3_bonn.RPG, n_timesteps and policy as in rl-zoo3, policy_kwargs as a "dict(...)"
# string; and `variants`, which only sb3-bonn reads (see README.md).
CartPole-v0:
  n_timesteps: !!float 5e5
  policy: 'GruPolicy'
  n_envs: 8
  n_episodes: 32
  learning_rate: lin_0.01
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_repr=16, n_gru=16)"
  # With epsilon 0.25 the 0.5 M steps end short (190.9 over 5 seeds); 1 M: 194.3 (benchmarks/TUNING.md).
  variants:
    - when: {epsilon: 0.25}
      n_timesteps: !!float 1e6

# Measured on seed 0 (benchmarks/TUNING.md): -3.63 on 100 episodes after 10 M steps, at the
# current-room limit (-4.18). With 32 environments the same 10 M steps buy fewer updates once
# the episodes' lengths spread (each update waits for its slowest episode): -13.5 on seed 0.
Rooms3x3-v0:
  n_timesteps: !!float 1e7
  policy: 'GruPolicy'
  n_envs: 8
  n_episodes: 32
  learning_rate: 0.003
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_repr=32, n_gru=32)"
  # With epsilon 0.25 the constant rate is unstable (train -174 at 8 M); decaying it over 10 M
  # steps: -33.8 and still learning; over 30 M, -15.7 and -104.4 (seeds 0-1); with a 0.01
  # entropy bonus over 20 M, -89.3, -156.2, -16.6 (seeds 0-2). Standardised advantages (which
  # give the bonus its weight) make the seeds that wandered learn: seed 1 -11.4, seed 0 -15.6
  # (tuning runs, benchmarks/TUNING.md).
  variants:
    - when: {epsilon: 0.25}
      n_timesteps: !!float 2e7
      learning_rate: lin_0.003
      ent_coef: 0.01
      normalize_advantage: true

# The settings of Rooms3x3-v0 on a 4 M step budget.
Rooms2x2-v0:
  n_timesteps: !!float 4e6
  policy: 'GruPolicy'
  n_envs: 8
  n_episodes: 32
  learning_rate: 0.003
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_repr=32, n_gru=32)"

# Measured on seed 0 (benchmarks/TUNING.md): 276.0 on 100 episodes after 12 M steps (paper
# 227.3). A rate of 0.003 on a state of 32 gave 189.8 after 4 M steps and collapsed now and then
# (to -62 at 8 M steps with an entropy bonus); the smaller rate on a state of 64 climbs steadily.
LunarLander-v3:
  n_timesteps: !!float 1.2e7
  policy: 'GruPolicy'
  n_envs: 8
  n_episodes: 32
  learning_rate: 0.001
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_repr=64, n_gru=64)"

# Continuous actions (benchmarks/continuous.py): the Gaussian actor on a short budget that fits
# one sweep on the shared machine; not tuned (the settings of BONN's entries).
Pendulum-v1:
  n_timesteps: !!float 5e5
  policy: 'GruPolicy'
  n_envs: 16
  n_episodes: 16
  learning_rate: 0.005
  gamma: 0.95
  normalize_advantage: true
  policy_kwargs: "dict(n_repr=16, n_gru=16)"

LunarLanderContinuous-v3:
  n_timesteps: !!float 5e5
  policy: 'GruPolicy'
  n_envs: 8
  n_episodes: 16
  learning_rate: 0.005
  gamma: 0.99
  normalize_advantage: true
  policy_kwargs: "dict(n_repr=32, n_gru=32)"
