# sb3-contrib RecurrentPPO, the peer a user would pick instead, on the full observation.
# Laid out as rl-zoo3's files; CartPole from rl-zoo3's ppo_lstm settings for CartPoleNoVel-v1
# (without the observation normalisation and with the default activation).
CartPole-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpLstmPolicy'
  n_envs: 8
  n_steps: 32
  batch_size: 256
  gae_lambda: 0.8
  gamma: 0.98
  n_epochs: 20
  ent_coef: 0.0
  learning_rate: lin_0.001
  clip_range: lin_0.2
  policy_kwargs: "dict(ortho_init=False, lstm_hidden_size=64, enable_critic_lstm=True, net_arch=dict(pi=[64], vf=[64]))"

# rl-zoo3's ppo_lstm settings for LunarLanderNoVel-v2, unchanged.
LunarLander-v3:
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  n_envs: 16
  n_steps: 1024
  batch_size: 64
  gae_lambda: 0.98
  gamma: 0.999
  n_epochs: 4
  ent_coef: 0.01

# No rl-zoo3 entry: its Acrobot-v1 ppo_lstm settings (a sparse, long-horizon task), with the
# Dict observation of the rooms, each rollout one minibatch, and a budget of about the wall time
# of a BONN run (RecurrentPPO ran 286 steps/s here with 64-step minibatches, not learning by
# 0.5 M steps; one 4096-step minibatch per epoch doubles its speed: benchmarks/TUNING.md).
Rooms3x3-v0:
  n_timesteps: !!float 5e5
  policy: 'MultiInputLstmPolicy'
  n_envs: 16
  n_steps: 256
  batch_size: 4096
  gae_lambda: 0.94
  gamma: 0.99
  n_epochs: 4
  ent_coef: 0.0
