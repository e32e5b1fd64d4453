# sb3-contrib RecurrentPPO, the peer a user would pick instead, on the full observation.
# rl-zoo3 format; CartPole from rl-zoo3's ppo_lstm settings for CartPoleNoVel-v1 (without the
# observation normalisation and with the default activation).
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
