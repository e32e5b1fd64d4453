"""Seeded learning tests: small budgets, thresholds that a broken update cannot clear."""

from sb3_bonn import BONN, RPG, evaluate


def test_rpg_learns_cartpole() -> None:
    model = RPG("GruPolicy", "CartPole-v0", n_envs=8, seed=0, learning_rate=0.01)
    model.learn(60_000)
    result = evaluate(model, "CartPole-v0", n_eval_episodes=20, seed=0)
    assert result["reward_mean"] >= 150  # a random policy scores about 22


def test_bonn_learns_cartpole_and_cuts_acquisitions() -> None:
    model = BONN("BonnPolicy", "CartPole-v0", acquisition_cost=0.5, n_envs=8, seed=0, learning_rate=0.02, gamma=0.95)
    model.learn(200_000)
    result = evaluate(model, "CartPole-v0", n_eval_episodes=20, seed=0)
    assert result["reward_mean"] >= 120
    assert result["obs_fraction"] <= 0.35  # starts at 0.5
