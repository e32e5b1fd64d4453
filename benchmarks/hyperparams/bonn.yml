# BONN hyperparameters, rl-zoo3 format: one entry per environment id. Constructor keywords of
# sb3_bonn.BONN; n_timesteps and policy as in rl-zoo3; policy_kwargs as a "dict(...)" string.
# What was tried is written down in benchmarks/README.md.
CartPole-v0:
  n_timesteps: !!float 3e6
  policy: 'BonnPolicy'
  n_envs: 8
  acquisition_cost: 0.5
  n_episodes: 32
  learning_rate: lin_0.03
  gamma: 0.98
  baseline: 'moving_average'
  max_grad_norm: 1.0
  policy_kwargs: "dict(n_x=5, n_y=5, n_gru=5, option_model='gru')"
