# SB3's PPO on the full observation, the feed-forward peer of the continuous-action benchmark
# (benchmarks/continuous.py). rl-zoo3 2.9's hyperparams/ppo.yml entries, unchanged but for
# LunarLanderContinuous's budget: 3e5 steps where the zoo trains 1e6, to fit one sweep on the
# shared machine beside BONN's and R-PG's 5e5.
Pendulum-v1:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_steps: 1024
  gae_lambda: 0.95
  gamma: 0.9
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  use_sde: True
  sde_sample_freq: 4

LunarLanderContinuous-v3:
  n_envs: 16
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_steps: 1024
  batch_size: 64
  gae_lambda: 0.98
  gamma: 0.999
  n_epochs: 4
  ent_coef: 0.01
