import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_bonn import BONN, RPG, AcquisitionWrapper, BonnPolicy


def rollout(policy, env: AcquisitionWrapper, seed: int, perturb: np.ndarray | None = None):
    """One episode with the policy; where ``perturb[t]`` is set, y_t is replaced by noise."""
    obs, _ = env.reset(seed=seed)
    state = policy.initial_state(1)
    noise = np.random.default_rng(seed)
    actions, states = [], []
    done, t = False, 0
    th.manual_seed(seed)
    while not done:
        if perturb is not None and t < len(perturb) and perturb[t]:
            obs = {"x": obs["x"], "y": noise.normal(0, 100, obs["y"].shape).astype(np.float32)}
        tensors = {k: th.as_tensor(v)[None] for k, v in obs.items()}
        with th.no_grad():
            action, _, state = policy.step(tensors, state)
        actions.append(action[0].numpy())
        states.append(th.cat(state, dim=-1)[0].numpy())
        obs, _, terminated, truncated, _ = env.step(action[0].numpy())
        done, t = terminated or truncated, t + 1
    return np.array(actions), np.array(states)


@pytest.mark.parametrize("kwargs", [{"option_model": "gru"}, {"option_model": "linear"}, {"n_y": None}])
def test_y_has_no_influence_without_acquisition(kwargs: dict) -> None:
    model = BONN("BonnPolicy", "CartPole-v1", acquisition_cost=0.1, seed=0, policy_kwargs=kwargs)
    if kwargs.get("n_y", 5) is None:  # y enters the option model raw: 5 + 4 inputs for the GRU
        assert model.policy.option_net.weight_ih.shape == (3 * 5, 5 + 4)
    env = AcquisitionWrapper(gym.make("CartPole-v1"), 0.1)
    for seed in range(5):
        actions, states = rollout(model.policy, env, seed)
        not_acquired = actions[:, 0] == 0
        assert 0 < not_acquired.sum() < len(actions)  # both kinds of step are exercised
        actions_p, states_p = rollout(model.policy, env, seed, perturb=not_acquired)
        np.testing.assert_array_equal(actions, actions_p)
        np.testing.assert_array_equal(states, states_p)
        # ...while perturbing y on the acquiring steps does change the states.
        _, states_q = rollout(model.policy, env, seed, perturb=~not_acquired)
        first = int(np.argmax(~not_acquired))
        assert not np.array_equal(states[first], states_q[first])


@pytest.mark.parametrize("algo", ["BonnPolicy", "DiscreteBonnPolicy", "GruPolicy"])
def test_recurrent_predict_contract(algo: str) -> None:
    model = (
        RPG("GruPolicy", "CartPole-v1", seed=0)
        if algo == "GruPolicy"
        else BONN(algo, "CartPole-v1", acquisition_cost=0.5, seed=0)
    )
    env = model.prepare_env("CartPole-v1", n_envs=3, seed=0)
    obs = env.reset()
    actions, state = model.predict(obs, state=None, episode_start=np.ones(3, dtype=bool), deterministic=True)
    assert actions.shape == (*env.action_space.shape[:0], 3, *env.action_space.shape)
    assert all(s.shape == (3, size) for s, size in zip(state, model.policy.state_sizes, strict=True))
    # A state with episode_start set is reset: the same as starting from no state at all.
    garbage = tuple(np.full_like(s, 3.0) for s in state)
    again, state_again = model.predict(obs, state=garbage, episode_start=np.ones(3, dtype=bool), deterministic=True)
    np.testing.assert_array_equal(actions, again)
    for a, b in zip(state, state_again, strict=True):
        np.testing.assert_allclose(a, b)
    # ...and without episode_start the state matters.
    _, state_cont = model.predict(obs, state=garbage, episode_start=np.zeros(3, dtype=bool), deterministic=True)
    assert not np.allclose(state_cont[0], state[0])
    # A single, non-vectorised observation gives a single action.
    single = {k: v[0] for k, v in obs.items()} if isinstance(obs, dict) else obs[0]
    one, _ = model.predict(single, deterministic=True)
    assert one.shape == env.action_space.shape
    # SB3's evaluate_policy runs the recurrent contract unchanged.
    rewards, lengths = evaluate_policy(model, env, n_eval_episodes=3, return_episode_rewards=True)
    assert len(rewards) == 3
    for reward, length in zip(rewards, lengths, strict=True):
        # Whole episodes, scored by the task's reward (CartPole's 1 a step): the Monitor sits
        # under the acquisition wrapper, so BONN's costs are not in SB3's episode statistics.
        assert length >= 8
        assert reward == length


def test_policies_reject_wrong_spaces_and_sizes() -> None:
    with pytest.raises(TypeError, match=r"Dict\(x=Box, y=Box\)"):
        RPG(BonnPolicy, "CartPole-v1")
    with pytest.raises(TypeError, match="Discrete action space"):
        RPG(
            "GruPolicy",
            make_vec_env("CartPole-v1", wrapper_class=AcquisitionWrapper, wrapper_kwargs={"acquisition_cost": 0.5}),
        )
    with pytest.raises(ValueError, match="n_x, n_y and n_gru"):
        BONN("BonnPolicy", "CartPole-v1", policy_kwargs={"n_x": 0})
