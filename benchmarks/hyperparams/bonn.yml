# BONN hyperparameters, laid out as rl-zoo3's files: one entry per environment id, constructor
# keywords of sb3_bonn.BONN, n_timesteps and policy as in rl-zoo3, policy_kwargs as a "dict(...)"
# string; and `variants` and the `lin_<rate>_from_<f>` schedule (a rate held for the fraction f of
# the training, then decayed to 0), which only sb3-bonn reads (see README.md): rl-zoo3 would drop
# the hold and pass `variants` on as a keyword, and its environments reach BONN unwrapped unless an
# `env_wrapper` entry names sb3_bonn.AcquisitionWrapper.
# What was tried is written down in benchmarks/TUNING.md.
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
  # At lambda 1 the acquisitions can die before they are useful unless lambda is warmed up: at
  # epsilon 0.25 on seed 0 (24.6 without, 162.2 at 19% obs with), and at epsilon 0 on 2 of the 5
  # seeds of the Table 1 sweep (41.3 and 42.0, no acquisitions left; benchmarks/TUNING.md).
  # At epsilon 0 the 4.5 M steps left the row at 5.1% obs against the paper's 5%; 6 M steps, with
  # lambda reaching 1 at the same 2.25 M, give 199.6 at 4.4% on the 5 seeds (benchmarks/TUNING.md).
  variants:
    - when: {acquisition_cost: 1.0}
      n_timesteps: !!float 4.5e6
      cost_warmup: 0.5
    - when: {acquisition_cost: 1.0, epsilon: 0.0}
      n_timesteps: !!float 6e6
      cost_warmup: 0.375
    # At lambda 0.5 and epsilon 0 the 3 M steps left the row at 6.9% obs against the paper's 6%;
    # 8 M steps with the rate held for the first half give 200.0 at 5.8% in tuning runs on the 5
    # seeds, and 199.5 at 5.8% in the Table 1 sweep, on other episodes. At epsilon 0.25 the 3 M
    # steps gave 176.0 at 23% (paper: 181.6 at 26%); the same 8 M steps took seeds 0 and 4 from
    # 175.3 and 168.9 to 188.2 and 179.5 at 22-23% in tuning runs (benchmarks/TUNING.md).
    - when: {acquisition_cost: 0.5}
      n_timesteps: !!float 8e6
      learning_rate: lin_0.03_from_0.5
    # The fast path's batch at epsilon 0: 128 batched environments and 128 episodes an update
    # (each environment records one), 16 M steps, the rate held at 0.06 for the first half. Seed 0:
    # 200.0 at 5.4% obs; 64 episodes an update gave 199.2 at 6.2% in 8 M steps and 200.0 at 4.5% in
    # 12 M, a third slower (benchmarks/TUNING.md). A state of 8 for 5: 199.4 at 5.2% on the 5 seeds
    # against 199.3 at 6.0%, the seeds whose gate settled at 10% looking at 5-6% (benchmarks/TUNING.md).
    - when: {acquisition_cost: 0.5, epsilon: 0.0}
      n_envs: 128
      n_episodes: 128
      n_timesteps: !!float 1.6e7
      learning_rate: lin_0.06_from_0.5
      policy_kwargs: "dict(n_gru=8)"
    # At lambda 1 and epsilon 0.25 the same 8 M steps (lambda at 1 by the same 2.25 M) gave 168.2
    # at 18% on the 5 seeds against the 4.5 M steps' 166.3 at 18%, the deterministic policy 170.6
    # against 172.3: no gain for 1.8 times the steps, so the 4.5 M steps stay (benchmarks/TUNING.md).
    # At lambda 1 and epsilon 0.25 the actor runs open-loop between looks, and a state of 5 left the
    # row at 166.3 at 18%; a state of 10 gave 170.2 at 19% on the 5 seeds in tuning runs and 168.9
    # at 19% in the Table 1 sweep, where the fixed period with the same state reached 169.2
    # (benchmarks/TUNING.md). A bonus of 0.1 on the entropy of the acquisition decision alone
    # (`gate_ent_coef`) gave 172.3 at 19% on the 5 seeds' tuning episodes, but 167.2 at 19% in the
    # Table 1 sweep: not taken. A learned critic as the baseline (`baseline: value`) gave 167.8 at
    # 21.5% on seeds 0-3 in tuning runs, against the moving average's 170.4 at 18.8%: not taken,
    # nor were 64 episodes per update (160.2 at 18.4% on the same seeds).
    - when: {acquisition_cost: 1.0, epsilon: 0.25}
      policy_kwargs: "dict(n_gru=10)"
    # At lambda 0.5 and epsilon 0.25 a state of 10 with lambda warmed up over the first quarter
    # gave 184.8-191.0 on 4 seeds in tuning runs, but 180.1 at 25% on the 5 seeds of the Table 1
    # sweep, against the state of 5's 180.5 at 23%: no gain, so the state of 5 stays
    # (benchmarks/TUNING.md).

# Lambda held at 0 for the first 5 M steps (the task is learned with y free), raised over the
# next 7 M, then 18 M steps at lambda 1, over which the learning rate decays to 0. The 5 seeds:
# 20 M steps (10 M at lambda 1), constant rate: -6.2 at 45% obs (paper: -7.4 at 36%); 30 M
# steps, constant rate: -5.2 at 40% (seed 3 at 28%, the others 40-46%, their training rate
# swinging by 0.05 from one million steps to the next); with the decay, -4.75 at 39% (seeds 1-2
# under 36%, seeds 3-4 at 44-45%; benchmarks/TUNING.md). The earlier warm-up alone (-7.72 at 34% after 10 M steps on seed
# 0) let the acquisitions die on seed 1 and, with 32 environments, on seed 0. 32 environments:
# 30 M steps in about 1,550 s; a step then buys fewer updates once the episodes' lengths
# spread, and this schedule was checked with 32.
Rooms3x3-v0:
  n_timesteps: !!float 3e7
  policy: 'BonnPolicy'
  n_envs: 32
  acquisition_cost: 1.0
  cost_delay: 0.166667
  cost_warmup: 0.233333
  n_episodes: 32
  learning_rate: lin_0.003_from_0.4
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_x=10, n_y=32, n_gru=32, option_model='gru')"
  # With x = position the actor can wander without y, and the acquisitions die before the goal
  # is found unless lambda rises over most of a longer run: -5.25 at 19% obs, 1.01 acquisitions
  # per room entered (seed 0, 8 environments, benchmarks/TUNING.md).
  variants:
    - when: {low_level: [position]}
      n_timesteps: !!float 2.5e7
      n_envs: 8
      cost_delay: 0.0
      cost_warmup: 0.8
      learning_rate: 0.003
    # With the action noise every schedule above lost its acquisitions as lambda rose, before the
    # task was learned. What made R-PG learn there (standardised advantages, a 0.01 entropy bonus,
    # 8 environments) and lambda held at 0 for the first 12 M of 36 M steps kept them: -17.72 at
    # 41% obs on seed 0 (the paper -16.3 at 61%; one tuning run, benchmarks/TUNING.md).
    - when: {epsilon: 0.25, low_level: null}
      n_timesteps: !!float 3.6e7
      n_envs: 8
      normalize_advantage: true
      ent_coef: 0.01
      cost_delay: 0.3333
      cost_warmup: 0.2
      learning_rate: lin_0.003_from_0.55

# The settings of Rooms3x3-v0 on a 4 M step budget (benchmarks/TUNING.md: the D-BONN runs).
Rooms2x2-v0:
  n_timesteps: !!float 4e6
  policy: 'BonnPolicy'
  n_envs: 8
  acquisition_cost: 1.0
  cost_warmup: 0.5
  n_episodes: 32
  learning_rate: 0.003
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_x=10, n_y=32, n_gru=32, option_model='gru')"
  # With epsilon 0.25 (the Pareto front), x = position, seed 0: standardised advantages and a
  # longer run give 0.44 at 32% obs at lambda 1 (6 M steps) and 1.44 at 15% at lambda 2 (8 M),
  # where the file's settings gave -59.2 at 22% at lambda 1 (benchmarks/TUNING.md).
  variants:
    - when: {epsilon: 0.25}
      n_timesteps: !!float 8e6
      cost_warmup: 0.6
      normalize_advantage: true

# The oracle maze (Section 5.5): x = the surroundings, y = the planner's instruction, which
# enters the option model as it is (n_y=None); N_x = 10 and N_gru = 5 as in the paper. A short
# horizon (gamma 0.7) and entropy bonuses let the actor learn to turn at bends without asking:
# 18% requests, 89% of them at junctions, 98% success (seed 0, benchmarks/TUNING.md); with
# gamma 0.99 it asks at every bend.
OracleMaze-v0:
  n_timesteps: !!float 8e6
  policy: 'BonnPolicy'
  n_envs: 8
  acquisition_cost: 1.0
  low_level: ['surroundings']
  cost_warmup: 0.5
  n_episodes: 32
  learning_rate: 0.003
  gamma: 0.7
  ent_coef: 0.01
  gate_ent_coef: 0.05
  baseline: 'moving_average'
  policy_kwargs: "dict(n_x=10, n_y=None, n_gru=5, option_model='gru')"

# Measured on seed 0, lambda 0.5, blind (benchmarks/TUNING.md): 266.3 at 14.7% obs after 12 M
# steps (paper: 221.2 at 16%; 8 M steps gave 251.8 at 22%). The feed-forward option model, as the
# paper uses here.
LunarLander-v3:
  n_timesteps: !!float 1.2e7
  policy: 'BonnPolicy'
  n_envs: 8
  acquisition_cost: 0.5
  cost_warmup: 0.5
  n_episodes: 32
  learning_rate: lin_0.005
  gamma: 0.99
  baseline: 'moving_average'
  policy_kwargs: "dict(n_x=5, n_y=32, n_gru=32, option_model='linear')"
  variants:
    # At lambda 5 the 8 M steps hovered (112.2 at 3.5% obs, seed 0; paper 210.5 at 6%); 12 M steps
    # with lambda warmed up over the first three quarters land: 258.4 at 5.5% (seed 0).
    - when: {acquisition_cost: 5.0}
      cost_warmup: 0.75
    # R-PG learned steadily only at a rate of 0.001 on a state of 64 (rpg.yml); with action noise
    # the same on BONN's option model and actor (seed 0, 12 M steps) gave 118.5 at 9.3% obs at lambda 0.5
    # (paper: 91.6 at 7%; the epsilon 0 settings 103.3 at 13.7% on 8 M steps) and 50.8 at 3.3% at
    # lambda 5 (paper: 90.4 at 4%; the epsilon 0 settings 32.3 at 5.5%): both rows' closest yet.
    - when: {epsilon: 0.25}
      learning_rate: 0.001
      policy_kwargs: "dict(n_y=64, n_gru=64)"
    # At lambda 5 with action noise the gate learned to look less before the actor could land
    # (train 28 at 8.8% obs at 4 M steps). Lambda held at 0 for the first 3 M steps and raised
    # to 5 by 9 M: 96.8 at 4.8% (seed 0; still rising at 12 M, train 107 at 5.1%) for the warm-up
    # over three quarters' 50.8 at 3.3% (paper: 90.4 at 4%). At lambda 0.5 a shorter warm-up (a
    # quarter) gave 72.1 at 11.0% for the half's 118.5 at 9.3%: not taken.
    - when: {epsilon: 0.25, acquisition_cost: 5.0}
      cost_delay: 0.25
      cost_warmup: 0.5

# Continuous actions (benchmarks/continuous.py): the Gaussian actor, blind, on a short budget
# that fits one sweep on the shared machine; not tuned. Pendulum's reward is -16 to 0 a step,
# LunarLander's tens: advantages standardised, lambda warmed up from 0 over the first half.
Pendulum-v1:
  n_timesteps: !!float 5e5
  policy: 'BonnPolicy'
  n_envs: 16
  acquisition_cost: 0.5
  cost_warmup: 0.5
  n_episodes: 16
  learning_rate: 0.005
  gamma: 0.95
  normalize_advantage: true
  policy_kwargs: "dict(n_x=5, n_y=16, n_gru=16, option_model='linear')"

LunarLanderContinuous-v3:
  n_timesteps: !!float 5e5
  policy: 'BonnPolicy'
  n_envs: 8
  acquisition_cost: 0.5
  cost_warmup: 0.5
  n_episodes: 16
  learning_rate: 0.005
  gamma: 0.99
  normalize_advantage: true
  policy_kwargs: "dict(n_x=5, n_y=32, n_gru=32, option_model='linear')"
