"""A hard budget of acquisitions per episode (not in the paper)."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_bonn import BONN, AcquisitionWrapper, evaluate
from sb3_bonn.common.vec_env import AcquisitionVecEnv


def test_the_wrapper_shows_the_budget_left_and_refuses_to_overspend() -> None:
    env = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, max_acquisitions=2)
    obs, _ = env.reset(seed=0)
    assert obs["x"][0] == 1.0  # the whole budget left, before the previous action's one-hot
    assert obs["can_acquire"] == 1.0
    obs, *_ = env.step(np.array([1, 0]))
    assert (obs["x"][0], obs["can_acquire"][0]) == (0.5, 1.0)
    obs, *_ = env.step(np.array([1, 1]))
    assert (obs["x"][0], obs["can_acquire"][0]) == (0.0, 0.0)
    obs, *_ = env.step(np.array([0, 1]))  # not acquiring is still allowed
    with pytest.raises(
        ValueError,
        match=r"^an acquisition was asked for after the episode's budget of 2 was spent: "
        r"the observation's 'can_acquire' is 0 there$",
    ):
        env.step(np.array([1, 0]))
    obs, _ = env.reset()
    assert obs["can_acquire"] == 1.0  # a new episode, a new budget
    with pytest.raises(ValueError, match="max_acquisitions"):
        AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, max_acquisitions=-1)


def test_the_vec_env_budget_is_the_wrappers() -> None:
    by_wrapper = make_vec_env("CartPole-v1", n_envs=3, seed=5, wrapper_class=AcquisitionWrapper,
                              wrapper_kwargs={"acquisition_cost": 0.5, "max_acquisitions": 3})  # fmt: skip
    by_vec_env = AcquisitionVecEnv(make_vec_env("CartPole-v1", n_envs=3, seed=5), 0.5, max_acquisitions=3)
    assert by_vec_env.observation_space == by_wrapper.observation_space
    obs_w, obs_v = by_wrapper.reset(), by_vec_env.reset()
    rng = np.random.default_rng(0)
    for _ in range(300):
        for key in obs_w:
            np.testing.assert_array_equal(obs_w[key], obs_v[key])
        sigma = (rng.random(3) < 0.5) & (obs_w["can_acquire"][:, 0] > 0)
        actions = np.stack([sigma.astype(np.int64), rng.integers(0, 2, 3)], axis=-1)
        obs_w, rew_w, done_w, _ = by_wrapper.step(actions)
        obs_v, rew_v, done_v, _ = by_vec_env.step(actions)
        np.testing.assert_allclose(rew_w, rew_v)
        np.testing.assert_array_equal(done_w, done_v)


@pytest.mark.parametrize("fast", [True, False])
def test_no_episode_exceeds_its_budget_in_training_or_evaluation(fast: bool) -> None:
    model = BONN("BonnPolicy", "CartPole-v1", acquisition_cost=0.0, max_acquisitions=2, n_episodes=8, n_envs=8, seed=0,
                 policy_kwargs={"fast": fast})  # fmt: skip
    model._setup_learn(10, None)
    model.collect_rollouts(model.env, model._init_callback(None), model.rollout_buffer, 8)
    batch = model.rollout_buffer.get()
    sigma = (batch.actions[..., 0] * batch.mask).sum(dim=0)
    assert sigma.max() == 2  # an untrained gate at no cost spends the budget, and no more
    # Where the budget was spent the gate's choice counts in no log-probability: only the action's does.
    ev = model.policy.evaluate_episodes(batch.observations, batch.actions)
    spent = (batch.observations["can_acquire"][..., 0] == 0) & batch.mask
    h = model.policy._actor_states(model.policy.x_net(batch.observations["x"]), model.policy.y_net(batch.observations["y"]),
                                   batch.actions[..., 0], None)[1]  # fmt: skip
    action_only = th.log_softmax(model.policy.action_net(h), -1).gather(-1, batch.actions[..., 1:2])[..., 0]
    th.testing.assert_close(ev.log_prob[spent], action_only[spent])
    assert spent.any()
    result = evaluate(model, "CartPole-v1", n_eval_episodes=8, seed=0)
    assert result["acquisitions_mean"] <= 2


def test_a_budget_of_zero_is_taken_and_every_observation_is_float32_within_its_space() -> None:
    # A budget of 0 is a legal setting (the agent never looks); -1 and True are not.
    never = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, max_acquisitions=0)
    obs, _ = never.reset(seed=0)
    assert (obs["x"][0], obs["can_acquire"][0]) == (0.0, 0.0)
    once = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, max_acquisitions=1)
    assert once.reset(seed=0)[0]["x"][0] == 1.0  # the one acquisition left: the whole budget
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match=r"^max_acquisitions is a number of acquisitions per episode, an integer >= 0"):
            AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, max_acquisitions=bad)
    # The split's arrays are float32, inside the declared spaces, for one environment and a VecEnv.
    env = AcquisitionWrapper(gym.make("CartPole-v1"), 0.5, low_level=[0, 2], max_acquisitions=3)
    venv = AcquisitionVecEnv(make_vec_env("CartPole-v1", n_envs=2), 0.5, [0, 2], max_acquisitions=3)
    obs, _ = env.reset(seed=0)
    batch = venv.reset()
    for _ in range(3):
        assert all(obs[k].dtype == np.float32 and batch[k].dtype == np.float32 for k in obs)
        assert env.observation_space.contains(obs)
        assert all(venv.observation_space.contains({k: v[i] for k, v in batch.items()}) for i in range(2))
        obs, *_ = env.step(np.array([1, 0]))
        batch, *_ = venv.step(np.array([[1, 0], [0, 1]]))
    assert env.observation_space["can_acquire"] == gym.spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
    assert (env.observation_space["x"].low[2], env.observation_space["x"].high[2]) == (0.0, 1.0)  # the fraction left
    assert obs["x"][2] == 0.0  # after the two kept values, the fraction left: 3 of 3 spent
